//! Run identity: which run of `vantage up` a piece of persisted state belongs to.
//!
//! `vantage up` gives every run an id (fresh, or the previous one with `--resume`), writes it to
//! `<out>/run.json` and hands it to every service as [`RUN_ID_ENV`]. Whatever a service persists
//! (the mapper's snapshot and scan journal) starts with a [`framed`] header holding that id, and is
//! restored only into the same run: a restart of a crashed service within a run picks its state up
//! again, a new run never inherits the last one's map. A service started by hand (no supervisor,
//! no [`RUN_ID_ENV`]) gets a fresh id of its own, so it starts fresh too; setting the variable by
//! hand to the id in a `run.json` resumes that run.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::RuntimeError;

/// Environment variable that carries the run id from `vantage up` to its services.
pub const RUN_ID_ENV: &str = "VANTAGE_RUN_ID";

/// Environment variable set to `1` by `vantage up --resume`: the run continues, so its services
/// must find their own persisted state (and refuse to start without it).
pub const RUN_RESUMED_ENV: &str = "VANTAGE_RUN_RESUMED";

/// Longest accepted run id, bytes (ids made here are `<hex nanos>-<hex pid>`, ≤ 25 characters;
/// longer ones are accepted from `run.json` up to this bound).
pub const MAX_RUN_ID_LEN: usize = 64;

/// Whether this process continues a resumed run ([`RUN_RESUMED_ENV`] = `1`).
pub fn resuming() -> bool {
    std::env::var(RUN_RESUMED_ENV).is_ok_and(|v| v == "1")
}

/// The run id in the header of the framed file at `path`, if it has one (reads the header only).
pub fn run_of_file(path: &Path) -> Option<String> {
    use std::io::Read;
    let mut head = vec![0u8; MAGIC.len() + 1 + MAX_RUN_ID_LEN];
    let mut f = std::fs::File::open(path).ok()?;
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(_) => return None,
        }
    }
    head.truncate(n);
    match unframe(&head, "") {
        Err(FrameError::OtherRun { found, .. }) => Some(found),
        _ => None,
    }
}

/// First bytes of every framed file: magic, then format version 1.
const MAGIC: &[u8; 8] = b"VNTGRUN1";

/// A fresh run id: wall-clock nanoseconds and this process's id, in hex (unique per host and run).
pub fn new_run_id() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!("{:x}-{:x}", nanos as u64, std::process::id())
}

/// This process's run id: [`RUN_ID_ENV`] if set (and valid), else a fresh one (and a log line saying
/// so, because state persisted by an earlier process will then not be restored).
pub fn current_run_id() -> String {
    match std::env::var(RUN_ID_ENV) {
        Ok(id) if valid_run_id(&id) => id,
        Ok(id) => {
            let fresh = new_run_id();
            tracing::warn!(%RUN_ID_ENV, given = %id.escape_debug(), run = %fresh, "the run id given is not 1..=64 characters of [0-9A-Za-z_-]: using a fresh one");
            fresh
        }
        Err(_) => {
            let fresh = new_run_id();
            tracing::info!(run = %fresh, "not started by vantage up ({RUN_ID_ENV} unset): a fresh run, persisted state of earlier runs is not restored");
            fresh
        }
    }
}

/// True for 1..=[`MAX_RUN_ID_LEN`] characters of `[0-9A-Za-z_-]`.
pub fn valid_run_id(id: &str) -> bool {
    (1..=MAX_RUN_ID_LEN).contains(&id.len())
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
}

/// `header ‖ body`: the magic, the run id's length (one byte) and the run id, then `body`.
pub fn framed(run_id: &str, body: &[u8]) -> Vec<u8> {
    let mut out = frame_header(run_id);
    out.extend_from_slice(body);
    out
}

/// The header [`framed`] puts before a body (a journal writes it once, then appends records).
pub fn frame_header(run_id: &str) -> Vec<u8> {
    let id = run_id.as_bytes();
    let len = id.len().min(MAX_RUN_ID_LEN);
    let mut out = Vec::with_capacity(MAGIC.len() + 1 + len);
    out.extend_from_slice(MAGIC);
    out.push(len as u8);
    out.extend_from_slice(&id[..len]);
    out
}

/// Why a framed file was not restored.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Not a framed file (older format, another file, or cut short in its header).
    #[error("not a Vantage state file (no run header)")]
    NoHeader,
    /// Written by another run.
    #[error("written by run {found}, this is run {expected}")]
    OtherRun {
        /// The file's run.
        found: String,
        /// This process's run.
        expected: String,
    },
}

/// The body of a framed file, if it belongs to run `run_id`.
pub fn unframe<'a>(bytes: &'a [u8], run_id: &str) -> Result<&'a [u8], FrameError> {
    let rest = bytes.strip_prefix(MAGIC).ok_or(FrameError::NoHeader)?;
    let (&len, rest) = rest.split_first().ok_or(FrameError::NoHeader)?;
    let len = usize::from(len);
    if len == 0 || len > MAX_RUN_ID_LEN || rest.len() < len {
        return Err(FrameError::NoHeader);
    }
    let (id, body) = rest.split_at(len);
    let found = std::str::from_utf8(id).map_err(|_| FrameError::NoHeader)?;
    if !valid_run_id(found) {
        return Err(FrameError::NoHeader);
    }
    if found != run_id {
        return Err(FrameError::OtherRun {
            found: found.to_string(),
            expected: run_id.to_string(),
        });
    }
    Ok(body)
}

/// `<out>/run.json`: the run whose results go to that folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The run id.
    pub run_id: String,
    /// The deploy file it was started from.
    pub deploy: String,
    /// Times this run was resumed.
    pub resumed: u32,
}

/// Path of the run record in result folder `out`.
pub fn record_path(out: &Path) -> PathBuf {
    out.join("run.json")
}

impl RunRecord {
    /// Reads `<out>/run.json` (for `--resume`); errors name the file and what is wrong with it.
    pub fn read(out: &Path) -> Result<Self, RuntimeError> {
        let path = record_path(out);
        let text = std::fs::read_to_string(&path).map_err(|source| RuntimeError::Io {
            path: format!(
                "{} (--resume needs the run record of an earlier run in this result folder)",
                path.display()
            ),
            source,
        })?;
        let rec: Self = serde_json::from_str(&text).map_err(|e| {
            RuntimeError::BadMessage(format!("{}: not a run record: {e}", path.display()))
        })?;
        if !valid_run_id(&rec.run_id) {
            return Err(RuntimeError::BadMessage(format!(
                "{}: run_id {:?} is not 1..=64 characters of [0-9A-Za-z_-]",
                path.display(),
                rec.run_id
            )));
        }
        Ok(rec)
    }

    /// Writes `<out>/run.json` (creating `out`; a temporary file renamed into place, so a crash
    /// never leaves half a record).
    pub fn write(&self, out: &Path) -> Result<(), RuntimeError> {
        std::fs::create_dir_all(out).map_err(|source| RuntimeError::Io {
            path: out.display().to_string(),
            source,
        })?;
        let path = record_path(out);
        let tmp = out.join("run.json.tmp");
        let text = serde_json::to_string_pretty(self).unwrap_or_default();
        std::fs::write(&tmp, text)
            .and_then(|()| std::fs::rename(&tmp, &path))
            .map_err(|source| RuntimeError::Io {
                path: path.display().to_string(),
                source,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_framed_body_comes_back_only_for_its_own_run() {
        let bytes = framed("run-a", b"payload");
        assert_eq!(unframe(&bytes, "run-a"), Ok(&b"payload"[..]));
        assert_eq!(
            unframe(&bytes, "run-b"),
            Err(FrameError::OtherRun {
                found: "run-a".into(),
                expected: "run-b".into()
            })
        );
        // An unframed file (the format before run ids), a header cut short, a bad id: no header.
        assert_eq!(unframe(b"payload", "run-a"), Err(FrameError::NoHeader));
        for cut in 0..MAGIC.len() + 1 + 5 {
            assert_eq!(
                unframe(&bytes[..cut], "run-a"),
                Err(FrameError::NoHeader),
                "cut at {cut}"
            );
        }
        let mut bad = bytes.clone();
        bad[MAGIC.len() + 1] = b'/';
        assert_eq!(unframe(&bad, "/un-a"), Err(FrameError::NoHeader));
        // The header of an empty body is the prefix of every framed body.
        assert!(bytes.starts_with(&frame_header("run-a")));
    }

    #[test]
    fn the_run_of_a_file_is_read_from_its_header_alone() {
        let dir = std::env::temp_dir().join(format!("vantage-runof-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        let f = dir.join("state.bin");
        std::fs::write(&f, framed("run-7", &[0u8; 100_000])).expect("write");
        assert_eq!(run_of_file(&f).as_deref(), Some("run-7"));
        std::fs::write(&f, b"VNTGRUN1").expect("write");
        assert_eq!(run_of_file(&f), None, "a header cut short");
        assert_eq!(run_of_file(&dir.join("missing")), None);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn fresh_ids_are_valid_and_distinct() {
        let a = new_run_id();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = new_run_id();
        assert!(valid_run_id(&a) && valid_run_id(&b), "{a} {b}");
        assert_ne!(a, b);
        assert!(!valid_run_id("") && !valid_run_id("a b") && !valid_run_id(&"x".repeat(65)));
    }

    #[test]
    fn the_run_record_round_trips_and_a_missing_one_names_its_file() {
        let dir = std::env::temp_dir().join(format!("vantage-runrec-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let e = RunRecord::read(&dir).unwrap_err().to_string();
        assert!(e.contains("run.json") && e.contains("--resume"), "{e}");
        let rec = RunRecord {
            run_id: "abc-1".into(),
            deploy: "deploy/single-host.toml".into(),
            resumed: 0,
        };
        rec.write(&dir).expect("write");
        assert_eq!(RunRecord::read(&dir).expect("read"), rec);
        std::fs::write(
            record_path(&dir),
            "{\"run_id\": \"../x\", \"deploy\": \"\", \"resumed\": 0}",
        )
        .expect("write");
        let e = RunRecord::read(&dir).unwrap_err().to_string();
        assert!(e.contains("run_id"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
