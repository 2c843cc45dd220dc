//! Two network namespaces for the robot/laptop split tests, and the certificates and settings
//! their hosts need (shared by `tests/runtime.rs` and `tests/ros2.rs`). Creating namespaces needs
//! root and iproute2.

#![allow(dead_code)] // each test crate uses a part of it

use std::path::{Path, PathBuf};
use std::process::Command;

/// Two network namespaces joined by a veth pair (10.42.0.1 robot, 10.42.0.2 laptop); removed on drop.
pub struct Netns {
    /// The robot's and the laptop's namespace.
    pub names: [String; 2],
}

impl Netns {
    /// Creates the pair (named after this process).
    pub fn create() -> Self {
        let id = std::process::id() % 10_000;
        let names = [format!("vtrobot{id}"), format!("vtlaptop{id}")];
        let run = |args: &[&str]| {
            let o = Command::new("ip").args(args).output().unwrap_or_else(|e| panic!("cannot run `ip {}`: {e}; network namespaces are needed (run as root with iproute2)", args.join(" ")));
            assert!(o.status.success(), "cannot create the network namespaces for the split test (`ip {}`: {}); this test needs root and iproute2", args.join(" "), String::from_utf8_lossy(&o.stderr));
        };
        let ns = Self {
            names: names.clone(),
        };
        let (a, b) = (&names[0], &names[1]);
        let (va, vb) = (format!("vta{id}"), format!("vtb{id}"));
        run(&["netns", "add", a]);
        run(&["netns", "add", b]);
        run(&["link", "add", &va, "type", "veth", "peer", "name", &vb]);
        run(&["link", "set", &va, "netns", a]);
        run(&["link", "set", &vb, "netns", b]);
        for (n, v, ip) in [(a, &va, "10.42.0.1/24"), (b, &vb, "10.42.0.2/24")] {
            run(&["-n", n, "addr", "add", ip, "dev", v]);
            run(&["-n", n, "link", "set", v, "up"]);
            run(&["-n", n, "link", "set", "lo", "up"]);
        }
        ns
    }

    /// The number in this pair's names (`vtrobot<id>`).
    pub fn id(&self) -> String {
        self.names[0].trim_start_matches("vtrobot").to_string()
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        for n in &self.names {
            let _ = Command::new("ip").args(["netns", "del", n]).status();
        }
    }
}

/// Certificates as a user makes them, with `vantage certs`: the pair's CA with the robot
/// (10.42.0.1), the laptop (10.42.0.2) and an `intruder` (valid, but a name no host accepts), and
/// a foreign CA with its own `laptop`.
pub fn make_certs(dir: &Path) -> (PathBuf, PathBuf) {
    let vantage = PathBuf::from(env!("CARGO_BIN_EXE_vantage"));
    let (pair, foreign) = (dir.join("certs"), dir.join("foreign"));
    for (out, hosts) in [
        (
            &pair,
            &["robot=10.42.0.1", "laptop=10.42.0.2", "intruder=10.42.0.2"][..],
        ),
        (&foreign, &["laptop=10.42.0.2"][..]),
    ] {
        let mut cmd = Command::new(&vantage);
        cmd.arg("certs").arg("--out").arg(out);
        for h in hosts {
            cmd.arg("--host").arg(h);
        }
        let o = cmd.output().expect("vantage certs");
        assert!(
            o.status.success(),
            "vantage certs: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    // Keys are the owner's only.
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(pair.join("robot.key"))
        .expect("robot.key")
        .permissions()
        .mode();
    assert_eq!(mode & 0o077, 0, "robot.key is readable by others: {mode:o}");
    (pair, foreign)
}

/// `VANTAGE_BUS__ZENOH__TLS__…` overrides naming host `name`'s files in `certs`.
pub fn tls_env(certs: &Path, name: &str) -> Vec<(&'static str, String)> {
    let f = |file: String| certs.join(file).display().to_string();
    vec![
        (
            "VANTAGE_BUS__ZENOH__TLS__ROOT_CA_CERTIFICATE",
            f("ca.pem".into()),
        ),
        (
            "VANTAGE_BUS__ZENOH__TLS__LISTEN_CERTIFICATE",
            f(format!("{name}.pem")),
        ),
        (
            "VANTAGE_BUS__ZENOH__TLS__LISTEN_PRIVATE_KEY",
            f(format!("{name}.key")),
        ),
        (
            "VANTAGE_BUS__ZENOH__TLS__CONNECT_CERTIFICATE",
            f(format!("{name}.pem")),
        ),
        (
            "VANTAGE_BUS__ZENOH__TLS__CONNECT_PRIVATE_KEY",
            f(format!("{name}.key")),
        ),
    ]
}
