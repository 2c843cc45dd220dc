//! `vantage certs --out DIR --host robot=10.42.0.1 --host laptop=10.42.0.2`: the certificates of a
//! robot/laptop pair for Zenoh's mutual TLS (docs/security.md).
//!
//! Writes a deployment CA (`ca.pem`, `ca.key`) and, per host, `<name>.pem` + `<name>.key`: an
//! ECDSA P-256 certificate signed by the CA whose common name is the host's name (what
//! `up.remote_common_names` of the other host lists) and whose subject alternative names are the
//! addresses the other host dials (an IP or a DNS name each; Zenoh checks them). A folder that
//! already holds `ca.pem` + `ca.key` made by this command keeps its CA, so a host can be added or
//! its certificate renewed later. Private keys are written readable by their owner only.

use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use clap::Args;
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};

/// The common name of every CA this command makes (a CA found in `--out` is rebuilt from its key
/// and this name, so it must be one of ours).
const CA_NAME: &str = "Vantage deployment CA";

/// Make the CA and the host certificates of a deployment (mutual TLS between robot and laptop).
#[derive(Args, Debug)]
pub struct CertsArgs {
    /// Folder to write ca.pem, ca.key and NAME.pem / NAME.key into (an existing ca.pem + ca.key
    /// there is reused).
    #[arg(long)]
    pub out: PathBuf,
    /// A host: NAME=ADDR[,ADDR...], e.g. robot=10.42.0.1,robot.local. NAME becomes the
    /// certificate's common name; each ADDR (IP or DNS name) is one the other host dials.
    #[arg(long = "host", required = true, value_name = "NAME=ADDR,...")]
    pub hosts: Vec<String>,
    /// Validity of the host certificates, days.
    #[arg(long, default_value_t = 825)]
    pub days: u32,
}

/// A host to certify.
#[derive(Debug, Clone, PartialEq, Eq)]
struct HostSpec {
    name: String,
    addrs: Vec<String>,
}

fn parse_host(arg: &str) -> Result<HostSpec> {
    let (name, addrs) = arg
        .split_once('=')
        .with_context(|| format!("--host {arg:?}: expected NAME=ADDR[,ADDR...]"))?;
    let ok = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
    if name.is_empty() || !name.chars().all(ok) {
        bail!("--host {arg:?}: the name {name:?} must be A-Z a-z 0-9 - _ (it names the files)");
    }
    if name == "ca" {
        bail!(
            "--host {arg:?}: \"ca\" names the CA's own files (ca.pem, ca.key); choose another name"
        );
    }
    let addrs: Vec<String> = addrs
        .split(',')
        .map(str::trim)
        .filter(|a| !a.is_empty())
        .map(String::from)
        .collect();
    if addrs.is_empty() {
        bail!("--host {arg:?}: no address (the IP or DNS name the other host dials)");
    }
    Ok(HostSpec {
        name: name.to_string(),
        addrs,
    })
}

/// Sets the validity of `p`: from yesterday (clocks differ a little) for `days` days.
fn set_validity(p: &mut CertificateParams, days: i64) {
    let today = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64)
        .div_euclid(86_400);
    let at = |day: i64| {
        let (y, m, d) = civil_from_days(day);
        rcgen::date_time_ymd(y, m, d)
    };
    p.not_before = at(today - 1);
    p.not_after = at(today + days);
}

/// Year, month, day of day `z` since 1970-01-01 (Howard Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i32, u8, u8) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u8;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u8;
    let y = (yoe + era * 400 + i64::from(m <= 2)) as i32;
    (y, m, d)
}

fn ca_params() -> Result<CertificateParams> {
    let mut p = CertificateParams::new(Vec::<String>::new())?;
    p.distinguished_name.push(DnType::CommonName, CA_NAME);
    p.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    p.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    set_validity(&mut p, 3650);
    Ok(p)
}

/// Writes `text` to `path` whole or not at all, refusing to replace a file: the text goes to a
/// temporary file beside it, which is then linked to `path` (fails if `path` exists) and removed.
/// `private` files are mode 0600.
fn write_new(path: &Path, text: &str, private: bool) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    // A temporary file left by a run that died half-way holds nothing anyone uses.
    let _ = std::fs::remove_file(&tmp);
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    if private {
        o.mode(0o600);
    }
    let written = o
        .open(&tmp)
        .and_then(|mut f| f.write_all(text.as_bytes()).and_then(|()| f.sync_all()))
        .with_context(|| format!("{}: cannot write it", tmp.display()));
    let linked = written.and_then(|()| {
        std::fs::hard_link(&tmp, path).with_context(|| {
            format!(
                "{}: cannot create it (already there? remove it to renew)",
                path.display()
            )
        })
    });
    let _ = std::fs::remove_file(&tmp);
    linked
}

/// What is already in the folder for one certificate + key pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PairOnDisk {
    /// Neither file: the pair is made.
    Absent,
    /// Both files.
    Complete,
}

/// Looks at `cert` and `key`: both or neither may exist; one without the other is an error that
/// names both (a half-written or half-deleted pair is never completed with a new half).
fn pair_on_disk(cert: &Path, key: &Path) -> Result<PairOnDisk> {
    match (cert.exists(), key.exists()) {
        (false, false) => Ok(PairOnDisk::Absent),
        (true, true) => Ok(PairOnDisk::Complete),
        (true, false) => bail!(
            "{} is there but {} is not: restore the key, or remove {} to make a new pair",
            cert.display(),
            key.display(),
            cert.display()
        ),
        (false, true) => bail!(
            "{} is there but {} is not: restore the certificate, or remove {} to make a new pair",
            key.display(),
            cert.display(),
            key.display()
        ),
    }
}

/// Runs `vantage certs`.
pub fn run(args: CertsArgs) -> Result<()> {
    let hosts: Vec<HostSpec> = args
        .hosts
        .iter()
        .map(|h| parse_host(h))
        .collect::<Result<_>>()?;
    for (i, h) in hosts.iter().enumerate() {
        if hosts[..i].iter().any(|o| o.name == h.name) {
            bail!("--host {}: named twice", h.name);
        }
    }
    if !(1..=36_500).contains(&args.days) {
        bail!("--days {}: must be 1..=36500 (100 years)", args.days);
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create the folder", args.out.display()))?;
    let (ca_pem, ca_key) = (args.out.join("ca.pem"), args.out.join("ca.key"));
    let host_files = |h: &HostSpec| {
        (
            args.out.join(format!("{}.pem", h.name)),
            args.out.join(format!("{}.key", h.name)),
        )
    };
    // Every refusal before the first file is written: a failed run leaves the folder as it was.
    let ca_state = pair_on_disk(&ca_pem, &ca_key)?;
    for h in &hosts {
        let (pem, keyf) = host_files(h);
        if pair_on_disk(&pem, &keyf)? == PairOnDisk::Complete {
            bail!(
                "{} and {} are already there: remove both to renew the certificate of {}",
                pem.display(),
                keyf.display(),
                h.name
            );
        }
    }
    let ca_params = ca_params()?;
    // Every key and certificate is made in memory first (a refusal of an address, say), so that a
    // failed run writes nothing; then the files, CA first.
    let (ca_keypair, new_ca) = if ca_state == PairOnDisk::Complete {
        let pem = std::fs::read_to_string(&ca_key)
            .with_context(|| format!("{}: read", ca_key.display()))?;
        let key = KeyPair::from_pem(&pem)
            .with_context(|| format!("{}: not a private key", ca_key.display()))?;
        (key, None)
    } else {
        let key = KeyPair::generate()?;
        let cert = ca_params.self_signed(&key)?;
        let files = (key.serialize_pem(), cert.pem());
        (key, Some(files))
    };
    let issuer = Issuer::from_params(&ca_params, &ca_keypair);
    let mut made = Vec::with_capacity(hosts.len());
    for h in &hosts {
        let mut p = CertificateParams::new(h.addrs.clone()).with_context(|| {
            format!(
                "--host {}: an address is neither an IP nor a DNS name",
                h.name
            )
        })?;
        p.distinguished_name
            .push(DnType::CommonName, h.name.as_str());
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        // Each host is a TLS server (it listens) and a client (it dials).
        p.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        p.use_authority_key_identifier_extension = true;
        set_validity(&mut p, i64::from(args.days));
        let key = KeyPair::generate()?;
        let cert = p.signed_by(&key, &issuer)?;
        made.push((h, key.serialize_pem(), cert.pem()));
    }
    match new_ca {
        None => println!("reusing the CA in {}", ca_pem.display()),
        Some((key, cert)) => {
            write_new(&ca_key, &key, true)?;
            write_new(&ca_pem, &cert, false)?;
            println!(
                "wrote the CA: {} (give it to every host), {} (keep it off the robot)",
                ca_pem.display(),
                ca_key.display()
            );
        }
    }
    for (h, key, cert) in made {
        let (pem, keyf) = host_files(h);
        // The key first: a run cut between the two leaves a key without a certificate, which the
        // next run names (never a certificate whose key is lost).
        write_new(&keyf, &key, true)?;
        write_new(&pem, &cert, false)?;
        println!(
            "wrote {} and {}: CN {}, addresses {}, valid {} days",
            pem.display(),
            keyf.display(),
            h.name,
            h.addrs.join(", "),
            args.days
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn args(out: &Path, hosts: &[&str]) -> CertsArgs {
        CertsArgs {
            out: out.to_path_buf(),
            hosts: hosts.iter().map(|h| h.to_string()).collect(),
            days: 30,
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("vantage-certs-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn listing(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .expect("folder")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_half_pair_is_refused_before_anything_is_written() {
        let d = scratch("half");
        run(args(&d, &["robot=10.42.0.1"])).expect("first run");
        // The CA's key is lost: a new CA would not match the hosts' certificates.
        std::fs::remove_file(d.join("ca.key")).expect("rm");
        let before = listing(&d);
        let e = run(args(&d, &["laptop=10.42.0.2"])).expect_err("refused");
        assert!(e.to_string().contains("ca.key is not"), "{e:#}");
        assert_eq!(listing(&d), before, "nothing written");
        // A host key without its certificate.
        let d = scratch("half-host");
        run(args(&d, &["robot=10.42.0.1"])).expect("first run");
        std::fs::remove_file(d.join("robot.pem")).expect("rm");
        let e = run(args(&d, &["robot=10.42.0.1"])).expect_err("refused");
        assert!(e.to_string().contains("robot.pem is not"), "{e:#}");
        assert!(!d.join("robot.pem").exists());
        // An address rcgen refuses (not ASCII), after a good host: nothing of either host, nor a CA, written.
        let d = scratch("bad-addr");
        std::fs::create_dir_all(&d).expect("mkdir");
        let e = run(args(&d, &["robot=10.42.0.1", "laptop=lä.ptop"])).expect_err("refused");
        assert!(e.to_string().contains("--host laptop"), "{e:#}");
        assert!(listing(&d).is_empty(), "written: {:?}", listing(&d));
    }

    #[test]
    fn an_existing_pair_is_never_replaced_and_the_ca_is_reused() {
        let d = scratch("renew");
        run(args(&d, &["robot=10.42.0.1"])).expect("first run");
        let (ca, robot) = (
            std::fs::read(d.join("ca.pem")).expect("ca"),
            std::fs::read(d.join("robot.key")).expect("key"),
        );
        // laptop is new, robot exists: refused as a whole, the laptop pair is not made either.
        let e = run(args(&d, &["laptop=10.42.0.2", "robot=10.42.0.1"])).expect_err("refused");
        assert!(e.to_string().contains("remove both to renew"), "{e:#}");
        assert!(!d.join("laptop.pem").exists() && !d.join("laptop.key").exists());
        run(args(&d, &["laptop=10.42.0.2"])).expect("second host");
        assert_eq!(
            std::fs::read(d.join("ca.pem")).expect("ca"),
            ca,
            "CA reused"
        );
        assert_eq!(std::fs::read(d.join("robot.key")).expect("key"), robot);
        assert_eq!(
            listing(&d),
            [
                "ca.key",
                "ca.pem",
                "laptop.key",
                "laptop.pem",
                "robot.key",
                "robot.pem"
            ],
            "no temporary files left"
        );
        let mode = std::fs::metadata(d.join("laptop.key"))
            .expect("meta")
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600, "private key mode");
    }

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(19_723), (2024, 1, 1));
        assert_eq!(civil_from_days(19_782), (2024, 2, 29));
    }

    #[test]
    fn hosts_are_name_equals_addresses() {
        assert_eq!(
            parse_host("robot=10.42.0.1, robot.local").expect("ok"),
            HostSpec {
                name: "robot".into(),
                addrs: vec!["10.42.0.1".into(), "robot.local".into()]
            }
        );
        for bad in [
            "robot",
            "=10.0.0.1",
            "ro/bot=10.0.0.1",
            "robot=",
            "ca=10.0.0.1",
        ] {
            assert!(parse_host(bad).is_err(), "{bad}");
        }
    }
}
