//! The in-process transport: a hub that hands bytes from publishers to subscribers synchronously,
//! so a service's unit tests see every message published after they subscribed, in order.

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex, MutexGuard};

/// Receives the key a message was published on and its bytes.
pub(crate) type ByteCallback = Arc<dyn Fn(&str, &[u8]) + Send + Sync>;

/// Shared in-process message hub; clone it into every [`crate::Bus`] that should talk.
#[derive(Clone, Default)]
pub struct MemoryHub {
    inner: Arc<Mutex<HubInner>>,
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

    pub(crate) fn declare_alive(&self, key: &str) -> MemoryAlive {
        *self.lock().alive.entry(key.to_string()).or_default() += 1;
        MemoryAlive {
            hub: self.clone(),
            key: key.to_string(),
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

/// Removes its callback from the hub when dropped.
pub(crate) struct MemorySubscription {
    hub: MemoryHub,
    key: String,
    id: u64,
}

impl Drop for MemorySubscription {
    fn drop(&mut self) {
        if let Some(v) = self.hub.lock().subscribers.get_mut(&self.key) {
            v.retain(|(id, _)| *id != self.id);
        }
    }
}

/// Withdraws its liveliness entry when dropped.
pub(crate) struct MemoryAlive {
    hub: MemoryHub,
    key: String,
}

impl Drop for MemoryAlive {
    fn drop(&mut self) {
        let mut inner = self.hub.lock();
        if let Some(n) = inner.alive.get_mut(&self.key) {
            *n -= 1;
            if *n == 0 {
                inner.alive.remove(&self.key);
            }
        }
    }
}
