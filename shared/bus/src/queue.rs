//! A subscriber's queue, filled by the transport's callback and drained by the service, with the
//! topic's delivery policy ([`Delivery`]):
//!
//! * [`Delivery::Every`] (events: scans, plan requests, answers): a bounded FIFO; a message that
//!   finds it full is dropped (counted), so what the consumer sees keeps its order.
//! * [`Delivery::Latest`] (state: the map, odometry, the clock, `cmd_vel`, tracker status): one slot; a new
//!   message replaces an unread old one, so a slow consumer always reads the newest state and never
//!   works through a backlog of stale ones.
//!
//! Async consumers wait on a [`tokio::sync::Notify`], threads outside a runtime on a condition
//! variable; the queue closes when the transport drops its sending side.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex, MutexGuard};

pub use vantage_msgs::topics::Delivery;

/// What [`Queue::push`] did with a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Pushed {
    /// Queued.
    Queued,
    /// Queued in place of an older unread message ([`Delivery::Latest`]).
    Replaced,
    /// Dropped: the queue was full ([`Delivery::Every`]).
    DroppedFull,
    /// Dropped: the consumer is gone.
    Closed,
}

struct State<T> {
    items: VecDeque<T>,
    closed: bool,
    consumer_gone: bool,
}

/// The queue between one transport callback and one subscriber.
pub(crate) struct Queue<T> {
    state: Mutex<State<T>>,
    capacity: usize,
    delivery: Delivery,
    notify: tokio::sync::Notify,
    condvar: Condvar,
}

impl<T> Queue<T> {
    /// A queue of `capacity` messages (1 for [`Delivery::Latest`], whatever `capacity` says).
    pub(crate) fn new(capacity: usize, delivery: Delivery) -> Self {
        let capacity = match delivery {
            Delivery::Latest => 1,
            Delivery::Every => capacity.max(1),
        };
        Self {
            state: Mutex::new(State {
                items: VecDeque::with_capacity(capacity.min(1024)),
                closed: false,
                consumer_gone: false,
            }),
            capacity,
            delivery,
            notify: tokio::sync::Notify::new(),
            condvar: Condvar::new(),
        }
    }

    fn lock(&self) -> MutexGuard<'_, State<T>> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Hands `msg` to the consumer under the queue's policy.
    pub(crate) fn push(&self, msg: T) -> Pushed {
        let outcome = {
            let mut s = self.lock();
            if s.consumer_gone {
                return Pushed::Closed;
            }
            if s.items.len() < self.capacity {
                s.items.push_back(msg);
                Pushed::Queued
            } else if self.delivery == Delivery::Latest {
                s.items.pop_front();
                s.items.push_back(msg);
                Pushed::Replaced
            } else {
                return Pushed::DroppedFull;
            }
        };
        self.wake();
        outcome
    }

    /// Marks the sending side gone: the consumer reads what is queued, then `None`.
    pub(crate) fn close(&self) {
        self.lock().closed = true;
        self.wake();
    }

    /// Marks the consumer gone: later pushes are dropped at once.
    pub(crate) fn abandon(&self) {
        let mut s = self.lock();
        s.consumer_gone = true;
        s.items.clear();
    }

    fn wake(&self) {
        self.notify.notify_one();
        self.condvar.notify_one();
    }

    /// The next message without waiting; `Err(())` once closed and empty.
    pub(crate) fn try_pop(&self) -> Result<Option<T>, ()> {
        let mut s = self.lock();
        match s.items.pop_front() {
            Some(m) => Ok(Some(m)),
            None if s.closed => Err(()),
            None => Ok(None),
        }
    }

    /// Waits for the next message; `None` once closed and empty. One consumer at a time.
    pub(crate) async fn pop(&self) -> Option<T> {
        loop {
            match self.try_pop() {
                Ok(Some(m)) => return Some(m),
                Err(()) => return None,
                // A push between the check and the wait leaves a permit: no wake-up is lost.
                Ok(None) => self.notify.notified().await,
            }
        }
    }

    /// As [`Queue::pop`], parking this thread (outside any async runtime).
    pub(crate) fn blocking_pop(&self) -> Option<T> {
        let mut s = self.lock();
        loop {
            if let Some(m) = s.items.pop_front() {
                return Some(m);
            }
            if s.closed {
                return None;
            }
            s = self.condvar.wait(s).unwrap_or_else(|p| p.into_inner());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn events_keep_their_order_and_drop_what_finds_the_queue_full() {
        let q = Queue::new(3, Delivery::Every);
        let pushed: Vec<Pushed> = (0..5).map(|i| q.push(i)).collect();
        assert_eq!(
            pushed,
            [
                Pushed::Queued,
                Pushed::Queued,
                Pushed::Queued,
                Pushed::DroppedFull,
                Pushed::DroppedFull
            ]
        );
        let got: Vec<i32> = std::iter::from_fn(|| q.try_pop().ok().flatten()).collect();
        assert_eq!(got, [0, 1, 2]);
    }

    #[test]
    fn state_keeps_only_the_newest_value() {
        let q = Queue::new(64, Delivery::Latest);
        assert_eq!(q.push(1), Pushed::Queued);
        assert_eq!(q.push(2), Pushed::Replaced);
        assert_eq!(q.push(3), Pushed::Replaced);
        assert_eq!(q.try_pop(), Ok(Some(3)));
        assert_eq!(q.try_pop(), Ok(None));
        assert_eq!(q.push(4), Pushed::Queued);
        assert_eq!(q.try_pop(), Ok(Some(4)));
    }

    #[test]
    fn a_closed_queue_hands_out_what_it_holds_then_ends() {
        let q = Queue::new(4, Delivery::Every);
        q.push(7);
        q.close();
        assert_eq!(q.blocking_pop(), Some(7));
        assert_eq!(q.blocking_pop(), None);
        let gone = Queue::new(4, Delivery::Every);
        gone.abandon();
        assert_eq!(gone.push(1), Pushed::Closed);
    }

    #[test]
    fn waiting_consumers_wake_for_a_message_and_for_the_close() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        let q = Arc::new(Queue::new(4, Delivery::Latest));
        let producer = {
            let q = q.clone();
            std::thread::spawn(move || {
                std::thread::sleep(std::time::Duration::from_millis(20));
                q.push(5);
                std::thread::sleep(std::time::Duration::from_millis(20));
                q.close();
            })
        };
        assert_eq!(rt.block_on(q.pop()), Some(5));
        assert_eq!(rt.block_on(q.pop()), None);
        producer.join().expect("producer");
        // The blocking side too.
        let q = Arc::new(Queue::new(4, Delivery::Every));
        let p = {
            let q = q.clone();
            std::thread::spawn(move || {
                std::thread::sleep(std::time::Duration::from_millis(20));
                q.push(9);
            })
        };
        assert_eq!(q.blocking_pop(), Some(9));
        p.join().expect("producer");
    }
}
