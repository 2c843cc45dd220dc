//! Reading NumPy `.npz` archives (a zip of `.npy` files), as written by `numpy.savez`.
//!
//! Only what weight files need: little-endian `f4`, `f8`, `i4` and `i8` arrays in C order. Anything else
//! (Fortran order, big-endian, object arrays) is refused with an error that names the file and the entry,
//! never guessed at.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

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

/// The element values of one array, in the file's own type.
#[derive(Clone, Debug, PartialEq)]
pub enum NpyData {
    /// `<f4`
    F32(Vec<f32>),
    /// `<f8`
    F64(Vec<f64>),
    /// `<i4` or `<i8` (widened)
    I64(Vec<i64>),
}

/// One array of an archive: shape (C order) and values.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyArray {
    /// Dimensions, outermost first (C order).
    pub shape: Vec<usize>,
    /// Values, row-major.
    pub data: NpyData,
}

impl NpyArray {
    /// The values converted to `f32` (f64 is rounded, integers cast).
    pub fn to_f32(&self) -> Vec<f32> {
        match &self.data {
            NpyData::F32(v) => v.clone(),
            NpyData::F64(v) => v.iter().map(|&x| x as f32).collect(),
            NpyData::I64(v) => v.iter().map(|&x| x as f32).collect(),
        }
    }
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
        let mut archive = zip::ZipArchive::new(file).map_err(|source| NpzError::Zip {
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
            let mut bytes = Vec::with_capacity(usize::try_from(entry.size()).unwrap_or(0));
            entry.read_to_end(&mut bytes).map_err(|e| NpzError::Entry {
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

/// Parses one `.npy` file (format versions 1, 2 and 3).
pub fn parse_npy(bytes: &[u8]) -> Result<NpyArray, String> {
    const MAGIC: &[u8] = b"\x93NUMPY";
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not an .npy file (bad magic)".into());
    }
    let major = bytes[6];
    let (header_len, header_start) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated header".into());
            }
            let len = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (usize::try_from(len).map_err(|_| "header too long")?, 12)
        }
        v => return Err(format!("unsupported .npy format version {v}")),
    };
    let data_start = header_start + header_len;
    let header = bytes
        .get(header_start..data_start)
        .ok_or("truncated header")
        .and_then(|h| std::str::from_utf8(h).map_err(|_| "header is not text"))?;
    let descr = dict_value(header, "descr").ok_or("header has no 'descr'")?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"');
    let fortran = dict_value(header, "fortran_order").ok_or("header has no 'fortran_order'")?;
    if fortran != "False" {
        return Err("Fortran-ordered arrays are not supported".into());
    }
    let shape_text = dict_value(header, "shape").ok_or("header has no 'shape'")?;
    let shape = parse_shape(shape_text)?;
    let count: usize = shape.iter().product();
    let payload = &bytes[data_start..];
    let elem = match descr {
        "<f4" | "<i4" => 4,
        "<f8" | "<i8" => 8,
        other => {
            return Err(format!(
                "unsupported dtype {other:?} (need little-endian f4, f8, i4 or i8)"
            ))
        }
    };
    if payload.len() != count * elem {
        return Err(format!(
            "data has {} bytes, shape {:?} of {descr} needs {}",
            payload.len(),
            shape,
            count * elem
        ));
    }
    let data = match descr {
        "<f4" => NpyData::F32(
            payload
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        ),
        "<f8" => NpyData::F64(
            payload
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect(),
        ),
        "<i4" => NpyData::I64(
            payload
                .chunks_exact(4)
                .map(|c| i64::from(i32::from_le_bytes([c[0], c[1], c[2], c[3]])))
                .collect(),
        ),
        _ => NpyData::I64(
            payload
                .chunks_exact(8)
                .map(|c| i64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect(),
        ),
    };
    Ok(NpyArray { shape, data })
}

/// The raw text of `'key': value` in a Python dict literal (value up to the next top-level comma).
fn dict_value<'a>(header: &'a str, key: &str) -> Option<&'a str> {
    let pattern = format!("'{key}':");
    let start = header.find(&pattern)? + pattern.len();
    let rest = header[start..].trim_start();
    if rest.starts_with('(') {
        let end = rest.find(')')?;
        return Some(&rest[..=end]);
    }
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    Some(rest[..end].trim())
}

fn parse_shape(text: &str) -> Result<Vec<usize>, String> {
    let inner = text.trim().trim_start_matches('(').trim_end_matches(')');
    inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| format!("bad shape {text}")))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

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
