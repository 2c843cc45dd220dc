//! Reading NumPy `.npz` archives (a zip of `.npy` files), as written by `numpy.savez`.
//!
//! The arrays are parsed by [`crate::npy`] (little-endian numeric arrays in C order). Anything else
//! (Fortran order, big-endian, object arrays) is refused with an error that names the file and the entry,
//! never guessed at. [`read_entry`] is the one way an archive entry is read (the datasets of
//! `vantage-train` use it too): it reserves at most 64 MiB up front whatever size the archive
//! declares, and reads no more than the declared size.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek};
use std::path::{Path, PathBuf};

pub use crate::npy::{parse_npy, NpyArray, NpyData};

/// Most bytes reserved up front for an archive entry, whatever size the archive declares (a forged
/// size must not allocate gigabytes); larger entries grow as they are read.
const MAX_RESERVE: u64 = 64 << 20;

/// Largest archive entry read (bytes, uncompressed): far above any dataset or weight file the
/// project writes, far below what would exhaust memory.
pub const MAX_ENTRY_BYTES: u64 = 8 << 30;

/// Reads a whole archive entry that declares `declared_size` uncompressed bytes. Never reads more
/// than it declares (a zip bomb stops there) nor more than [`MAX_ENTRY_BYTES`]; an entry that holds
/// more is an error.
pub fn read_entry(entry: &mut impl Read, declared_size: u64) -> std::io::Result<Vec<u8>> {
    if declared_size > MAX_ENTRY_BYTES {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("entry declares {declared_size} bytes, more than the {MAX_ENTRY_BYTES} read"),
        ));
    }
    let mut bytes = Vec::with_capacity(declared_size.min(MAX_RESERVE) as usize);
    entry.take(declared_size + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > declared_size {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("entry holds more than the {declared_size} bytes it declares"),
        ));
    }
    Ok(bytes)
}

/// Why an `.npz` archive (or one of its `.npy` entries) could not be read.
#[derive(Debug, thiserror::Error)]
pub enum NpzError {
    /// The archive file could not be opened or read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The archive.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is not a readable zip archive.
    #[error("{path}: not a valid npz (zip) archive: {source}")]
    Zip {
        /// The archive.
        path: PathBuf,
        /// The underlying error.
        source: zip::result::ZipError,
    },
    /// One `.npy` entry is malformed or of an unsupported kind.
    #[error("{path}: entry `{entry}`: {problem}")]
    Entry {
        /// The archive.
        path: PathBuf,
        /// The entry inside the archive.
        entry: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A required array is absent.
    #[error("{path}: no array named `{key}` (has: {available})")]
    MissingKey {
        /// The archive.
        path: PathBuf,
        /// The key that was asked for.
        key: String,
        /// The keys the archive does have, comma separated.
        available: String,
    },
    /// An array has another shape than the one required.
    #[error("{path}: array `{key}` has shape {found:?}, expected {expected:?}")]
    Shape {
        /// The archive.
        path: PathBuf,
        /// The array.
        key: String,
        /// Its shape in the file.
        found: Vec<usize>,
        /// The shape that was required.
        expected: Vec<usize>,
    },
}

/// All arrays of one `.npz` file, by key (the entry name without `.npy`), in sorted order.
#[derive(Clone, Debug)]
pub struct Npz {
    path: PathBuf,
    arrays: BTreeMap<String, NpyArray>,
}

impl Npz {
    /// Reads every array of the archive at `path`.
    pub fn read(path: &Path) -> Result<Self, NpzError> {
        let file = File::open(path).map_err(|source| NpzError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_reader(std::io::BufReader::new(file), path)
    }

    /// Reads every array of an archive held in memory; `path` only names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, NpzError> {
        Self::from_reader(std::io::Cursor::new(bytes), path)
    }

    fn from_reader(reader: impl Read + Seek, path: &Path) -> Result<Self, NpzError> {
        let mut archive = zip::ZipArchive::new(reader).map_err(|source| NpzError::Zip {
            path: path.to_path_buf(),
            source,
        })?;
        let mut arrays = BTreeMap::new();
        for i in 0..archive.len() {
            let mut entry = archive.by_index(i).map_err(|source| NpzError::Zip {
                path: path.to_path_buf(),
                source,
            })?;
            let name = entry.name().to_string();
            let size = entry.size();
            let bytes = read_entry(&mut entry, size).map_err(|e| NpzError::Entry {
                path: path.to_path_buf(),
                entry: name.clone(),
                problem: format!("cannot decompress: {e}"),
            })?;
            let array = parse_npy(&bytes).map_err(|problem| NpzError::Entry {
                path: path.to_path_buf(),
                entry: name.clone(),
                problem,
            })?;
            let key = name.strip_suffix(".npy").unwrap_or(&name).to_string();
            arrays.insert(key, array);
        }
        Ok(Self {
            path: path.to_path_buf(),
            arrays,
        })
    }

    /// The archive's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The keys, sorted.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.arrays.keys().map(String::as_str)
    }

    /// The array named `key`.
    pub fn get(&self, key: &str) -> Result<&NpyArray, NpzError> {
        self.arrays.get(key).ok_or_else(|| NpzError::MissingKey {
            path: self.path.clone(),
            key: key.to_string(),
            available: self.arrays.keys().cloned().collect::<Vec<_>>().join(", "),
        })
    }

    /// The array named `key` as `f32`, after checking that its shape is `expected`.
    pub fn f32_with_shape(&self, key: &str, expected: &[usize]) -> Result<Vec<f32>, NpzError> {
        let array = self.get(key)?;
        if array.shape != expected {
            return Err(NpzError::Shape {
                path: self.path.clone(),
                key: key.to_string(),
                found: array.shape.clone(),
                expected: expected.to_vec(),
            });
        }
        Ok(array.to_f32())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_entry_is_read_up_to_its_declared_size_and_no_further() {
        let bytes = vec![7u8; 100];
        assert_eq!(read_entry(&mut &bytes[..], 100).expect("exact"), bytes);
        let e = read_entry(&mut &bytes[..], 99).expect_err("holds more than it declares");
        assert!(e.to_string().contains("99"), "{e}");
        let e = read_entry(&mut &bytes[..], MAX_ENTRY_BYTES + 1).expect_err("too large");
        assert!(e.to_string().contains("declares"), "{e}");
        // Declaring more than it holds is fine: the npy parser checks the length it needs.
        assert_eq!(read_entry(&mut &bytes[..], 1000).expect("short").len(), 100);
    }

    /// Sets the uncompressed size that the central directory declares for every entry (a 4-byte
    /// edit per entry of an otherwise valid archive).
    pub(crate) fn forge_declared_sizes(zip: &mut [u8], size: u32) -> usize {
        let mut edited = 0;
        let mut i = 0;
        while i + 46 <= zip.len() {
            if zip[i..i + 4] == *b"PK\x01\x02" {
                zip[i + 24..i + 28].copy_from_slice(&size.to_le_bytes());
                edited += 1;
                i += 46;
            } else {
                i += 1;
            }
        }
        edited
    }

    #[test]
    fn a_published_archive_with_forged_entry_sizes_is_an_error_not_an_abort() {
        // Issue 9: a 4-byte edit of a published .npz made import-published allocate 4 GB.
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/fixtures/reference/published_weights/gain_estimator.npz");
        let good = std::fs::read(&path).expect("fixture");
        let keys: Vec<String> = Npz::from_bytes(&good, &path)
            .expect("the fixture reads")
            .keys()
            .map(String::from)
            .collect();
        assert!(!keys.is_empty());
        // Declaring 4 GiB per entry reserves at most 64 MiB and reads only the bytes that are
        // there: the arrays come out as they are.
        let mut huge = good.clone();
        assert!(forge_declared_sizes(&mut huge, 0xFFFF_FFF0) >= keys.len());
        let read = Npz::from_bytes(&huge, Path::new("forged.npz")).map_err(|e| e.to_string());
        let read_keys: Vec<String> = read
            .expect("bounded read")
            .keys()
            .map(String::from)
            .collect();
        assert_eq!(read_keys, keys);
        // Declaring less than the entry holds is an error naming the archive and the entry.
        let mut small = good.clone();
        forge_declared_sizes(&mut small, 3);
        match Npz::from_bytes(&small, Path::new("forged.npz")) {
            Ok(_) => panic!("an entry larger than it declares was read"),
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains("forged.npz") && e.contains("entry"), "{e}");
            }
        }
        // Declared beyond what read_entry takes at all.
        let e = read_entry(&mut &good[..], u64::MAX).expect_err("too large");
        assert!(e.to_string().contains("declares"), "{e}");
    }

    #[test]
    fn arbitrary_bytes_are_not_an_archive() {
        for bytes in [&b""[..], b"PK\x05\x06", b"PK\x03\x04\x00\x00", &[0xff; 64]] {
            let e = Npz::from_bytes(bytes, Path::new("x.npz")).expect_err("not a zip");
            assert!(e.to_string().starts_with("x.npz"), "{e}");
        }
    }

    fn npy(descr: &str, shape: &str, payload: &[u8]) -> Vec<u8> {
        let mut header =
            format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(
            &u16::try_from(header.len())
                .expect("short header")
                .to_le_bytes(),
        );
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(payload);
        out
    }

    #[test]
    fn parses_f4_matrix_and_scalar_vector() {
        let payload: Vec<u8> = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let a = parse_npy(&npy("<f4", "(2, 3)", &payload)).expect("parses");
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.to_f32(), vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let b = parse_npy(&npy("<i8", "(1,)", &7i64.to_le_bytes())).expect("parses");
        assert_eq!(b.data, NpyData::I64(vec![7]));
        let c = parse_npy(&npy("<f8", "()", &2.5f64.to_le_bytes())).expect("parses");
        assert_eq!(c.shape, Vec::<usize>::new());
        assert_eq!(c.to_f32(), vec![2.5]);
    }

    #[test]
    fn refuses_wrong_length_and_dtype() {
        let err = parse_npy(&npy("<f4", "(2, 3)", &[0u8; 8])).expect_err("too short");
        assert!(err.contains("needs 24"), "{err}");
        let err = parse_npy(&npy(">f4", "(1,)", &[0u8; 4])).expect_err("big endian");
        assert!(err.contains("unsupported dtype"), "{err}");
        assert!(parse_npy(b"hello world").is_err());
    }
}
