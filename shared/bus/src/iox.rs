//! The iceoryx2 transport: one node per process in this host's domain (file prefix), a
//! publish-subscribe service per topic — codec bytes in a shared-memory slice, or a fixed-shape
//! `#[repr(C)]` payload — and an event service per topic that wakes subscribers.
//!
//! Each subscriber drains its samples, decodes or converts them (reading a fixed-shape sample in
//! place) and hands them to the subscriber's bounded queue: woken by the tokio reactor on the event
//! service's file descriptor (`wake = "event"`), or polled by a thread (`wake = "spin"`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use iceoryx2::node::Node;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::prelude::*;
use iceoryx2::service::ipc_threadsafe;
use vantage_msgs::DecodeError;

use crate::fixed::FixedShape;

use crate::config::{IoxSettings, IoxWake};
use crate::error::BusError;

type Svc = ipc_threadsafe::Service;

/// What a byte subscriber calls with each sample's payload (on the thread that drains it).
pub(crate) type SampleCallback = Box<dyn Fn(&[u8]) + Send + 'static>;

fn ierr<'a>(what: &'static str, key: &'a str) -> impl FnOnce(String) -> BusError + 'a {
    move |reason| BusError::Iceoryx2 {
        what,
        key: key.to_string(),
        reason,
    }
}

/// A process's iceoryx2 node in this host's domain (internal; named in [`crate::Carrier`]).
pub struct IoxNode {
    node: Node<Svc>,
    settings: IoxSettings,
}

impl IoxNode {
    pub(crate) fn new(settings: &IoxSettings, node_name: &str) -> Result<Self, BusError> {
        let mut config = iceoryx2::config::Config::default();
        let prefix = format!("{}_", settings.domain);
        config.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|e| ierr("using the domain prefix", &prefix)(format!("{e:?}")))?;
        let name = NodeName::new(node_name)
            .map_err(|e| ierr("naming the node", node_name)(format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            // Signals belong to the service's shutdown handling, not to iceoryx2.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(|e| ierr("creating the node", node_name)(format!("{e:?}")))?;
        Ok(Self {
            node,
            settings: settings.clone(),
        })
    }

    fn service_name(key: &str) -> Result<ServiceName, BusError> {
        ServiceName::new(key).map_err(|e| ierr("naming the service", key)(format!("{e:?}")))
    }

    fn notifier(&self, key: &str) -> Result<Notifier<Svc>, BusError> {
        let s = &self.settings;
        let event = self
            .node
            .service_builder(&Self::service_name(key)?)
            .event()
            .max_notifiers(s.max_publishers)
            .max_listeners(s.max_subscribers)
            .max_nodes(s.max_nodes)
            .open_or_create()
            .map_err(|e| ierr("opening the event service", key)(format!("{e:?}")))?;
        event
            .notifier_builder()
            .create()
            .map_err(|e| ierr("creating a notifier on", key)(format!("{e:?}")))
    }

    fn listener(&self, key: &str) -> Result<iceoryx2::port::listener::Listener<Svc>, BusError> {
        let s = &self.settings;
        let event = self
            .node
            .service_builder(&Self::service_name(key)?)
            .event()
            .max_notifiers(s.max_publishers)
            .max_listeners(s.max_subscribers)
            .max_nodes(s.max_nodes)
            .open_or_create()
            .map_err(|e| ierr("opening the event service", key)(format!("{e:?}")))?;
        event
            .listener_builder()
            .create()
            .map_err(|e| ierr("creating a listener on", key)(format!("{e:?}")))
    }

    fn pubsub_builder<P: ?Sized + IceoryxSend + std::fmt::Debug>(
        &self,
        key: &str,
    ) -> Result<iceoryx2::service::builder::publish_subscribe::Builder<P, (), Svc>, BusError> {
        let s = &self.settings;
        Ok(self
            .node
            .service_builder(&Self::service_name(key)?)
            .publish_subscribe::<P>()
            .max_publishers(s.max_publishers)
            .max_subscribers(s.max_subscribers)
            .max_nodes(s.max_nodes)
            .subscriber_max_buffer_size(s.buffer_size)
            .history_size(0)
            .enable_safe_overflow(true))
    }

    pub(crate) fn bytes_publisher(&self, key: &str) -> Result<BytesPub, BusError> {
        let factory = self
            .pubsub_builder::<[u8]>(key)?
            .open_or_create()
            .map_err(|e| ierr("opening the byte service", key)(format!("{e:?}")))?;
        let publisher = factory
            .publisher_builder()
            .initial_max_slice_len(self.settings.initial_slice_len)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| ierr("creating a publisher on", key)(format!("{e:?}")))?;
        Ok(BytesPub {
            publisher,
            notifier: self.notifier(key)?,
        })
    }

    pub(crate) fn fixed_publisher<T: FixedShape>(
        &self,
        key: &str,
    ) -> Result<FixedPub<T>, BusError> {
        let factory = self
            .pubsub_builder::<T::Fixed>(key)?
            .open_or_create()
            .map_err(|e| ierr("opening the fixed-shape service", key)(format!("{e:?}")))?;
        let publisher = factory
            .publisher_builder()
            .create()
            .map_err(|e| ierr("creating a publisher on", key)(format!("{e:?}")))?;
        Ok(FixedPub {
            publisher,
            notifier: self.notifier(key)?,
        })
    }

    /// Not generic (the callback is boxed), so that iceoryx2's service builder is compiled once, in
    /// this crate, rather than into every binary for every message type.
    pub(crate) fn bytes_subscriber(
        &self,
        key: &str,
        deliver: SampleCallback,
    ) -> Result<IoxSubscription, BusError> {
        let factory = self
            .pubsub_builder::<[u8]>(key)?
            .open_or_create()
            .map_err(|e| ierr("opening the byte service", key)(format!("{e:?}")))?;
        let subscriber = factory
            .subscriber_builder()
            .create()
            .map_err(|e| ierr("creating a subscriber on", key)(format!("{e:?}")))?;
        let listener = self.listener(key)?;
        let k = key.to_string();
        self.spawn(key, listener, move || loop {
            match subscriber.receive() {
                Ok(Some(sample)) => deliver(sample.payload()),
                Ok(None) => return,
                Err(e) => {
                    tracing::warn!(key = %k, error = ?e, "iceoryx2 receive failed");
                    return;
                }
            }
        })
    }

    pub(crate) fn fixed_subscriber<T: FixedShape>(
        &self,
        key: &str,
        deliver: impl Fn(Result<T, DecodeError>) + Send + 'static,
    ) -> Result<IoxSubscription, BusError> {
        let factory = self
            .pubsub_builder::<T::Fixed>(key)?
            .open_or_create()
            .map_err(|e| ierr("opening the fixed-shape service", key)(format!("{e:?}")))?;
        let subscriber = factory
            .subscriber_builder()
            .create()
            .map_err(|e| ierr("creating a subscriber on", key)(format!("{e:?}")))?;
        let listener = self.listener(key)?;
        let k = key.to_string();
        self.spawn(key, listener, move || loop {
            match subscriber.receive() {
                Ok(Some(sample)) => deliver(T::from_fixed(sample.payload())),
                Ok(None) => return,
                Err(e) => {
                    tracing::warn!(key = %k, error = ?e, "iceoryx2 receive failed");
                    return;
                }
            }
        })
    }

    /// Starts what waits for samples and calls `drain` to take them all:
    /// * event mode on a multi-threaded tokio runtime (every service's): a task that waits on the
    ///   listener's file descriptor through the runtime's reactor — the worker that wakes drains
    ///   the samples into the subscriber's queue, and the service's task usually runs next on the
    ///   same worker, so a hop costs one wake-up of a parked thread instead of two;
    /// * event mode elsewhere (a current-thread runtime, which runs tasks only while it is driven):
    ///   a thread blocked on the listener;
    /// * spin mode: a thread that polls.
    ///
    /// The ports live in a slot shared with the returned [`IoxSubscription`], whose drop empties it,
    /// so they are released before the drop returns, whichever runs the drain.
    fn spawn(
        &self,
        key: &str,
        listener: iceoryx2::port::listener::Listener<Svc>,
        drain: impl Fn() + Send + 'static,
    ) -> Result<IoxSubscription, BusError> {
        let ports: SharedPorts = Arc::new(Mutex::new(Some(Ports {
            drain: Box::new(drain),
            listener,
        })));
        match self.settings.wake {
            IoxWake::Event => match tokio::runtime::Handle::try_current() {
                Ok(rt) if rt.runtime_flavor() == tokio::runtime::RuntimeFlavor::MultiThread => {
                    Self::spawn_reactor_task(key, &rt, ports)
                }
                _ => Self::spawn_thread(key, ports, IoxWake::Event),
            },
            IoxWake::Spin => Self::spawn_thread(key, ports, IoxWake::Spin),
        }
    }

    fn spawn_reactor_task(
        key: &str,
        runtime: &tokio::runtime::Handle,
        ports: SharedPorts,
    ) -> Result<IoxSubscription, BusError> {
        use std::os::fd::BorrowedFd;
        use tokio::io::unix::AsyncFd;
        use tokio::io::Interest;
        let fd = {
            let guard = lock(&ports);
            let Some(p) = guard.as_ref() else {
                return Err(ierr("waiting on the event of", key)("no ports".into()));
            };
            // SAFETY: `native_handle` returns the descriptor the listener owns and keeps open for
            // its whole life; the listener is alive (and locked) here. The descriptor is only
            // borrowed to duplicate it, so the reactor registers a descriptor of its own that no
            // other code closes.
            #[allow(unsafe_code)]
            let borrowed =
                unsafe { BorrowedFd::borrow_raw(p.listener.file_descriptor().native_handle()) };
            borrowed
                .try_clone_to_owned()
                .map_err(|e| ierr("duplicating the event descriptor of", key)(e.to_string()))?
        };
        let _entered = runtime.enter();
        // SAFETY: `fd` is an `OwnedFd` that the `AsyncFd` owns: it stays open and refers to the
        // same file description for the `AsyncFd`'s whole life. (The runtime must have its IO
        // driver enabled, as every runtime of ours does.)
        #[allow(unsafe_code)]
        let readable = unsafe { AsyncFd::register_with_interest(fd, Interest::READABLE) }
            .map_err(|e| ierr("registering the event descriptor of", key)(e.to_string()))?;
        let k = key.to_string();
        let slot = ports.clone();
        let task = runtime.spawn(async move {
            loop {
                if !drain_ports(&slot) {
                    return;
                }
                let Ok(mut ready) = readable.readable().await else {
                    tracing::warn!(key = %k, "iceoryx2 event descriptor failed: subscriber stops");
                    return;
                };
                // Take the pending notifications; the readiness is cleared only when there were
                // none (tokio keeps it if a new one arrived meanwhile), so no wake-up is lost.
                let _ = ready.try_io(|_| match take_notifications(&slot) {
                    Some(Ok(n)) if n > 0 => Ok(()),
                    Some(Err(e)) => {
                        tracing::warn!(key = %k, error = %e, "iceoryx2 event wait failed");
                        Err(std::io::ErrorKind::WouldBlock.into())
                    }
                    _ => Err(std::io::ErrorKind::WouldBlock.into()),
                });
            }
        });
        Ok(IoxSubscription {
            ports,
            stop: Arc::new(AtomicBool::new(false)),
            thread: None,
            task: Some(task),
        })
    }

    fn spawn_thread(
        key: &str,
        ports: SharedPorts,
        wake: IoxWake,
    ) -> Result<IoxSubscription, BusError> {
        let stop = Arc::new(AtomicBool::new(false));
        let stop_thread = stop.clone();
        let slot = ports.clone();
        let k = key.to_string();
        let thread = std::thread::Builder::new()
            .name(format!("iox-{}", key.rsplit('/').next().unwrap_or(key)))
            .spawn(move || {
                while !stop_thread.load(Ordering::Relaxed) && drain_ports(&slot) {
                    match wake {
                        IoxWake::Event => {
                            let waited = lock(&slot)
                                .as_ref()
                                .map(|p| p.listener.timed_wait(|_| {}, STOP_CHECK));
                            if let Some(Err(e)) = waited {
                                tracing::warn!(key = %k, error = ?e, "iceoryx2 event wait failed");
                                std::thread::sleep(STOP_CHECK);
                            }
                        }
                        IoxWake::Spin => std::hint::spin_loop(),
                    }
                }
            })
            .map_err(|e| ierr("starting the subscriber thread for", key)(e.to_string()))?;
        Ok(IoxSubscription {
            ports,
            stop,
            thread: Some(thread),
            task: None,
        })
    }
}

/// How long a subscriber thread blocks on its listener at most before checking whether it should
/// stop.
const STOP_CHECK: Duration = Duration::from_millis(50);

/// A subscriber's ports: the drain (owning the iceoryx2 subscriber) and the event listener.
struct Ports {
    drain: Box<dyn Fn() + Send>,
    listener: iceoryx2::port::listener::Listener<Svc>,
}

/// The ports, shared between the subscription and what runs the drain; `None` once dropped.
type SharedPorts = Arc<Mutex<Option<Ports>>>;

fn lock(ports: &SharedPorts) -> std::sync::MutexGuard<'_, Option<Ports>> {
    ports.lock().unwrap_or_else(|p| p.into_inner())
}

/// Drains every sample; `false` once the subscription is dropped.
fn drain_ports(ports: &SharedPorts) -> bool {
    match lock(ports).as_ref() {
        Some(p) => {
            (p.drain)();
            true
        }
        None => false,
    }
}

/// Takes the pending notifications without waiting: how many, or `None` once dropped.
fn take_notifications(ports: &SharedPorts) -> Option<Result<u64, String>> {
    lock(ports)
        .as_ref()
        .map(|p| p.listener.try_wait(|_| {}).map_err(|e| format!("{e:?}")))
}

/// Publishes codec bytes into shared-memory slices.
pub struct BytesPub {
    publisher: IoxPublisher<Svc, [u8], ()>,
    notifier: Notifier<Svc>,
}

impl BytesPub {
    pub(crate) fn send(&self, bytes: &[u8]) -> Result<(), String> {
        let sample = self
            .publisher
            .loan_slice_uninit(bytes.len())
            .map_err(|e| format!("loan of {} bytes: {e:?}", bytes.len()))?;
        sample
            .write_from_slice(bytes)
            .send()
            .map_err(|e| format!("send: {e:?}"))?;
        self.notifier
            .notify()
            .map_err(|e| format!("notify: {e:?}"))?;
        Ok(())
    }
}

/// Publishes fixed-shape payloads.
pub(crate) struct FixedPub<T: FixedShape> {
    publisher: IoxPublisher<Svc, T::Fixed, ()>,
    notifier: Notifier<Svc>,
}

impl<T: FixedShape> FixedPub<T> {
    /// Loans a sample, writes `msg` into it in place and sends it: no twin is built and copied.
    pub(crate) fn send(&self, msg: &T) -> Result<(), FixedSendError> {
        let mut sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| FixedSendError::Transport(format!("loan: {e:?}")))?;
        // SAFETY: `FixedShape` is an unsafe trait whose implementors promise that every bit pattern
        // of `T::Fixed` is a valid value; all zeros, written here over the whole payload, is one.
        #[allow(unsafe_code)]
        let mut sample = unsafe {
            sample.payload_mut().as_mut_ptr().write_bytes(0, 1);
            sample.assume_init()
        };
        msg.write_fixed(sample.payload_mut())
            .map_err(FixedSendError::TooLarge)?;
        sample
            .send()
            .map_err(|e| FixedSendError::Transport(format!("send: {e:?}")))?;
        self.notifier
            .notify()
            .map_err(|e| FixedSendError::Transport(format!("notify: {e:?}")))?;
        Ok(())
    }
}

/// Why a fixed-shape payload was not sent.
#[derive(Debug)]
pub(crate) enum FixedSendError {
    /// The message does not fit its twin.
    TooLarge(crate::fixed::ToFixedError),
    /// iceoryx2 refused (loan, send or notify).
    Transport(String),
}

/// Stops the subscriber when dropped: its ports are released at once (the slot is emptied), a
/// thread is stopped and joined (at most one wait period, 50 ms), a reactor task aborted — so
/// nothing is left in `/dev/shm` and the ports no longer count against the service's limits.
pub(crate) struct IoxSubscription {
    ports: SharedPorts,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    task: Option<tokio::task::JoinHandle<()>>,
}

impl Drop for IoxSubscription {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(task) = self.task.take() {
            task.abort();
        }
        drop(lock(&self.ports).take());
        if let Some(t) = self.thread.take() {
            if t.join().is_err() {
                tracing::error!("iceoryx2 subscriber thread panicked");
            }
        }
    }
}
