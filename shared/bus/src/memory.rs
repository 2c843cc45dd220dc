//! The in-process transport: a hub that hands bytes from publishers to subscribers synchronously,
//! so a service's unit tests see every message published after they subscribed, in order.

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex, MutexGuard};

/// Receives the key a message was published on and its bytes.
pub(crate) type ByteCallback = Arc<dyn Fn(&str, &[u8]) + Send + Sync>;

/// Receives a liveliness key that came (`true`) or went (`false`).
pub(crate) type AliveCallback = Arc<dyn Fn(&str, bool) + Send + Sync>;

/// Shared in-process message hub; clone it into every [`crate::Bus`] that should talk.
#[derive(Clone, Default)]
pub struct MemoryHub {
    inner: Arc<Mutex<HubInner>>,
    /// Held from a liveliness change to the end of its watchers' calls, so that every watcher
    /// hears the changes of a key in the order they happened (its callbacks must not declare or
    /// drop liveliness themselves).
    alive_order: Arc<Mutex<()>>,
}

impl std::fmt::Debug for MemoryHub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("MemoryHub")
    }
}

#[derive(Default)]
struct HubInner {
    subscribers: HashMap<String, Vec<(u64, ByteCallback)>>,
    next_id: u64,
    alive: BTreeMap<String, usize>,
    /// Watchers of liveliness keys: id, key prefix, callback.
    alive_watchers: Vec<(u64, String, AliveCallback)>,
}

impl HubInner {
    /// The watchers of `key`, to be called once the hub's lock is released.
    fn watchers_of(&self, key: &str) -> Vec<AliveCallback> {
        self.alive_watchers
            .iter()
            .filter(|(_, prefix, _)| key.starts_with(prefix.as_str()))
            .map(|(_, _, cb)| cb.clone())
            .collect()
    }
}

impl MemoryHub {
    /// A new, empty hub.
    pub fn new() -> Self {
        Self::default()
    }

    fn lock(&self) -> MutexGuard<'_, HubInner> {
        // A panicking subscriber callback cannot leave the maps half-updated; keep going.
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Hands `bytes` to the subscribers of `key` and to those of `<parent>/*` (a key expression
    /// that takes every last chunk, as Zenoh's `*` does), in the order they subscribed.
    pub(crate) fn publish(&self, key: &str, bytes: &[u8]) {
        let callbacks: Vec<ByteCallback> = {
            let inner = self.lock();
            let every_last = key
                .rsplit_once('/')
                .map(|(parent, _)| format!("{parent}/*"));
            let mut subs: Vec<&(u64, ByteCallback)> = [Some(key), every_last.as_deref()]
                .into_iter()
                .flatten()
                .filter_map(|k| inner.subscribers.get(k))
                .flatten()
                .collect();
            subs.sort_by_key(|(id, _)| *id);
            subs.into_iter().map(|(_, cb)| cb.clone()).collect()
        };
        for cb in callbacks {
            cb(key, bytes);
        }
    }

    pub(crate) fn subscribe(&self, key: &str, callback: ByteCallback) -> MemorySubscription {
        let mut inner = self.lock();
        let id = inner.next_id;
        inner.next_id += 1;
        inner
            .subscribers
            .entry(key.to_string())
            .or_default()
            .push((id, callback));
        MemorySubscription {
            hub: self.clone(),
            key: key.to_string(),
            id,
        }
    }

    /// Declares `key` alive until the returned guard drops; watchers hear of it when it is the
    /// key's first declaration.
    pub(crate) fn declare_alive(&self, key: &str) -> MemoryAlive {
        let _order = self.alive_order.lock().unwrap_or_else(|p| p.into_inner());
        let came = {
            let mut inner = self.lock();
            let n = inner.alive.entry(key.to_string()).or_default();
            *n += 1;
            if *n == 1 {
                inner.watchers_of(key)
            } else {
                Vec::new()
            }
        };
        for cb in came {
            cb(key, true);
        }
        MemoryAlive {
            hub: self.clone(),
            key: key.to_string(),
        }
    }

    /// Calls `callback` for every liveliness key starting with `prefix` that comes or goes from
    /// now on, until the returned guard drops.
    pub(crate) fn watch_alive(&self, prefix: &str, callback: AliveCallback) -> MemoryAliveWatch {
        let mut inner = self.lock();
        let id = inner.next_id;
        inner.next_id += 1;
        inner
            .alive_watchers
            .push((id, prefix.to_string(), callback));
        MemoryAliveWatch {
            hub: self.clone(),
            id,
        }
    }

    pub(crate) fn alive_with_prefix(&self, prefix: &str) -> Vec<String> {
        self.lock()
            .alive
            .keys()
            .filter(|k| k.starts_with(prefix))
            .cloned()
            .collect()
    }
}

/// Takes the entries of `v` that `gone` picks out of it, for the caller to drop once the hub's
/// lock is released (a callback dropped under it could not use the hub).
fn take_where<T>(v: &mut Vec<T>, gone: impl Fn(&T) -> bool) -> Vec<T> {
    let (taken, kept) = std::mem::take(v).into_iter().partition(gone);
    *v = kept;
    taken
}

/// Removes its callback from the hub when dropped.
pub(crate) struct MemorySubscription {
    hub: MemoryHub,
    key: String,
    id: u64,
}

impl Drop for MemorySubscription {
    /// The callback is dropped after the hub's lock is released.
    fn drop(&mut self) {
        let _removed = match self.hub.lock().subscribers.get_mut(&self.key) {
            Some(v) => take_where(v, |(id, _)| *id == self.id),
            None => Vec::new(),
        };
    }
}

/// Withdraws its liveliness entry when dropped.
pub(crate) struct MemoryAlive {
    hub: MemoryHub,
    key: String,
}

impl Drop for MemoryAlive {
    fn drop(&mut self) {
        let _order = self
            .hub
            .alive_order
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        let went = {
            let mut inner = self.hub.lock();
            match inner.alive.get_mut(&self.key) {
                Some(n) if *n > 1 => {
                    *n -= 1;
                    Vec::new()
                }
                Some(_) => {
                    inner.alive.remove(&self.key);
                    inner.watchers_of(&self.key)
                }
                None => Vec::new(),
            }
        };
        for cb in went {
            cb(&self.key, false);
        }
    }
}

/// Removes its liveliness watcher from the hub when dropped.
pub(crate) struct MemoryAliveWatch {
    hub: MemoryHub,
    id: u64,
}

impl Drop for MemoryAliveWatch {
    /// The watcher's callback is dropped after the hub's lock is released.
    fn drop(&mut self) {
        let _removed = take_where(&mut self.hub.lock().alive_watchers, |(id, _, _)| {
            *id == self.id
        });
    }
}
