//! A link with faults between the two namespaces of a `Netns`, in place of its veth pair.
//!
//! `tc qdisc … netem loss 5% delay 50ms` needs the kernel's `sch_netem`, which the CI kernel does
//! not have (nor `act_gact`), so the link is emulated here with the same semantics: a TUN device
//! in each namespace (`vtu<id>a` 10.42.0.1, `vtu<id>b` 10.42.0.2) and this process between them,
//! passing every IP packet on after `delay` or dropping it with probability `loss` (seeded), and
//! dropping everything while partitioned. TCP (and so TLS and Zenoh) sees lost segments,
//! retransmissions and a stalled link exactly as over netem.
//!
//! `unsafe`: TUNSETIFF and poll(2), the only way to attach to a TUN device; nothing else in the
//! tests is unsafe.
#![allow(unsafe_code)]

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What the link does now; shared with its threads.
#[derive(Debug, Default)]
pub struct Faults {
    /// Every packet is dropped while set.
    pub partitioned: AtomicBool,
    /// Packets passed on and dropped so far.
    pub passed: AtomicU64,
    pub dropped: AtomicU64,
    stop: AtomicBool,
}

/// The running link; stopped (and its devices gone) when dropped.
pub struct FaultyLink {
    pub faults: Arc<Faults>,
    threads: Vec<JoinHandle<()>>,
}

fn open_tun(name: &str) -> std::io::Result<File> {
    let f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open("/dev/net/tun")?;
    // SAFETY: ifreq is plain data; all zeros is a valid value.
    let mut ifr: libc::ifreq = unsafe { std::mem::zeroed() };
    for (d, s) in ifr.ifr_name.iter_mut().zip(name.bytes()) {
        *d = s as libc::c_char;
    }
    ifr.ifr_ifru.ifru_flags = (libc::IFF_TUN | libc::IFF_NO_PI) as libc::c_short;
    // SAFETY: TUNSETIFF reads and writes one ifreq, which lives across the call.
    let rc = unsafe { libc::ioctl(f.as_raw_fd(), libc::TUNSETIFF, &mut ifr) };
    if rc < 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(f)
}

fn readable(f: &File, timeout_ms: i32) -> bool {
    let mut p = libc::pollfd {
        fd: f.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one pollfd, valid for the call.
    unsafe { libc::poll(&mut p, 1, timeout_ms) > 0 }
}

/// One direction: read from `from`, drop or delay, write to `to`.
fn pump(
    from: Arc<File>,
    to: Arc<File>,
    faults: Arc<Faults>,
    loss: f64,
    delay: Duration,
    seed: u64,
) -> [JoinHandle<()>; 2] {
    let (tx, rx) = mpsc::sync_channel::<(Instant, Vec<u8>)>(16_384);
    let f = faults.clone();
    let reader = std::thread::spawn(move || {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut buf = vec![0u8; 65_536];
        while !f.stop.load(Ordering::Relaxed) {
            if !readable(&from, 50) {
                continue;
            }
            let Ok(n) = (&*from).read(&mut buf) else {
                continue;
            };
            let lost = rng.gen::<f64>() < loss;
            if f.partitioned.load(Ordering::Relaxed) || lost {
                f.dropped.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            if tx
                .try_send((Instant::now() + delay, buf[..n].to_vec()))
                .is_err()
            {
                f.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    });
    let writer = std::thread::spawn(move || loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok((at, pkt)) => {
                let now = Instant::now();
                if at > now {
                    std::thread::sleep(at - now);
                }
                if (&*to).write(&pkt).is_ok() {
                    faults.passed.fetch_add(1, Ordering::Relaxed);
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if faults.stop.load(Ordering::Relaxed) {
                    return;
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => return,
        }
    });
    [reader, writer]
}

impl FaultyLink {
    /// Replaces the veth pair of `ns` by the emulated link: `loss` in each direction, `delay`
    /// one way (so RTT = 2 × delay).
    pub fn between(ns: &super::Netns, loss: f64, delay: Duration, seed: u64) -> Self {
        let id = ns.id();
        let ip = |args: &[&str]| {
            let o = std::process::Command::new("ip")
                .args(args)
                .output()
                .expect("ip");
            assert!(
                o.status.success(),
                "`ip {}`: {}",
                args.join(" "),
                String::from_utf8_lossy(&o.stderr)
            );
        };
        ip(&["-n", &ns.names[0], "link", "del", &format!("vta{id}")]);
        let mut files = Vec::new();
        for (n, dev, addr) in [
            (&ns.names[0], format!("vtu{id}a"), "10.42.0.1/24"),
            (&ns.names[1], format!("vtu{id}b"), "10.42.0.2/24"),
        ] {
            let f = open_tun(&dev).unwrap_or_else(|e| {
                panic!("cannot create TUN device {dev} (/dev/net/tun, root): {e}")
            });
            ip(&["link", "set", &dev, "netns", n]);
            ip(&["-n", n, "addr", "add", addr, "dev", &dev]);
            ip(&["-n", n, "link", "set", &dev, "up"]);
            files.push(Arc::new(f));
        }
        let faults = Arc::new(Faults::default());
        let mut threads = Vec::new();
        threads.extend(pump(
            files[0].clone(),
            files[1].clone(),
            faults.clone(),
            loss,
            delay,
            seed,
        ));
        threads.extend(pump(
            files[1].clone(),
            files[0].clone(),
            faults.clone(),
            loss,
            delay,
            seed + 1,
        ));
        Self { faults, threads }
    }

    pub fn partition(&self, on: bool) {
        self.faults.partitioned.store(on, Ordering::Relaxed);
    }
}

impl Drop for FaultyLink {
    fn drop(&mut self) {
        self.faults.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
