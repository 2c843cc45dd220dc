//! What the bus's integration tests share: certificates made for the test.

use std::net::TcpListener;
use std::path::{Path, PathBuf};

use vantage_bus::{BusConfig, Settings};

/// A CA and one certificate for 127.0.0.1 named `common_name` (its CN), as PEM files in `dir`:
/// (ca, cert, key).
pub fn certificates(dir: &Path, common_name: &str) -> (PathBuf, PathBuf, PathBuf) {
    use rcgen::{
        BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer,
        KeyPair, KeyUsagePurpose,
    };
    std::fs::create_dir_all(dir).expect("certificate folder");
    let mut ca = CertificateParams::new(Vec::<String>::new()).expect("ca params");
    ca.distinguished_name.push(DnType::CommonName, "test CA");
    ca.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca_key = KeyPair::generate().expect("ca key");
    let ca_cert = ca.self_signed(&ca_key).expect("ca cert");
    let issuer = Issuer::from_params(&ca, &ca_key);
    let mut host = CertificateParams::new(vec!["127.0.0.1".to_string()]).expect("host params");
    host.distinguished_name
        .push(DnType::CommonName, common_name);
    host.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ServerAuth,
        ExtendedKeyUsagePurpose::ClientAuth,
    ];
    let host_key = KeyPair::generate().expect("host key");
    let host_cert = host.signed_by(&host_key, &issuer).expect("host cert");
    let files = (
        dir.join("ca.pem"),
        dir.join(format!("{common_name}.pem")),
        dir.join(format!("{common_name}.key")),
    );
    std::fs::write(&files.0, ca_cert.pem()).expect("write ca");
    std::fs::write(&files.1, host_cert.pem()).expect("write cert");
    std::fs::write(&files.2, host_key.serialize_pem()).expect("write key");
    (files.0, files.1, files.2)
}

/// A TCP port free on loopback now.
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

/// A bus on TLS with `zenoh` endpoint lines and lease `lease_s` (the time the *other* side waits
/// for this one before it drops the link: Zenoh expires a link on the peer's lease).
pub fn config(zenoh: &str, lease_s: f64, ca: &Path, cert: &Path, key: &Path) -> BusConfig {
    let toml = format!(
        "[bus]\nrobot_id = \"tb3\"\ndefault_transport = \"zenoh\"\n[bus.zenoh]\n{zenoh}\nlease_s = {lease_s}\n\
         [bus.zenoh.tls]\nroot_ca_certificate = {ca:?}\nlisten_certificate = {cert:?}\n\
         listen_private_key = {key:?}\nconnect_certificate = {cert:?}\nconnect_private_key = {key:?}\n"
    );
    Settings::builder()
        .toml(&toml)
        .without_env()
        .build()
        .expect("settings")
        .bus()
        .expect("bus config")
}
