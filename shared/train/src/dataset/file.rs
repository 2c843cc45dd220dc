//! The dataset's `.npz` file: writing, reading back with every shape and the header checked, and
//! merging shards.

use super::{
    Dataset, DatasetHeader, ACTION_LEN, COND_LEN, DATASET_FORMAT, DATASET_FORMAT_VERSION, MAP25_LEN,
};
use std::io::Write;
use std::path::{Path, PathBuf};
use vantage_core::encoding::ENCODING_VERSION;
use vantage_learn::npy::{self, Element};

/// Why a dataset could not be made, written, read or merged.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A setting is out of range; the message names it.
    #[error("{0}")]
    Config(String),
    /// The file could not be created, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is not a readable zip archive (or one entry of it is not).
    #[error("{path}: not a valid .npz (zip) file: {source}")]
    Zip {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: zip::result::ZipError,
    },
    /// An array is missing, of the wrong type or of the wrong shape.
    #[error("{path}: array `{array}`: {problem}")]
    Array {
        /// The file.
        path: PathBuf,
        /// The array.
        array: String,
        /// What is wrong.
        problem: String,
    },
    /// The header is unreadable or does not match this build or the arrays.
    #[error("{path}: header: {problem}")]
    Header {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// Shards that cannot be joined.
    #[error("merge: {0}")]
    Merge(String),
}

/// How the arrays are stored in the zip.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    /// Uncompressed (fastest; what `numpy.savez` writes).
    Stored,
    /// Deflate (what `numpy.savez_compressed` writes; the one-hot conditions shrink ≈ 20×).
    Deflate,
}

impl Dataset {
    /// Writes the dataset to `path` as `.npz` (arrays as in the module doc, `header` last).
    pub fn write(&self, path: &Path, compression: Compression) -> Result<(), DatasetError> {
        self.check_lengths()
            .map_err(|problem| DatasetError::Header {
                path: path.to_path_buf(),
                problem,
            })?;
        let io = |source| DatasetError::Io {
            path: path.to_path_buf(),
            source,
        };
        let zerr = |source| DatasetError::Zip {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut zip = zip::ZipWriter::new(std::io::BufWriter::new(file));
        let m = self.len();
        let header_json = serde_json::to_vec_pretty(&self.header)
            .map_err(|e| DatasetError::Config(format!("header: {e}")))?;
        let entries: Vec<(&str, Vec<u8>)> = vec![
            ("cond", npy::encode(&self.cond, &[m, COND_LEN])),
            ("map25", npy::encode(&self.map25, &[m, MAP25_LEN])),
            ("action", npy::encode(&self.action, &[m, ACTION_LEN])),
            ("gain", npy::encode(&self.gain, &[m])),
            ("time_s", npy::encode(&self.time_s, &[m])),
            ("kind", npy::encode(&self.kind, &[m])),
            ("map_id", npy::encode(&self.map_id, &[m])),
            ("world_seed", npy::encode(&self.world_seed, &[m])),
            ("robot_yaw", npy::encode(&self.robot_yaw, &[m])),
            ("header", npy::encode(&header_json, &[header_json.len()])),
        ];
        for (name, bytes) in entries {
            let options = zip::write::SimpleFileOptions::default()
                .compression_method(match compression {
                    Compression::Stored => zip::CompressionMethod::Stored,
                    Compression::Deflate => zip::CompressionMethod::Deflated,
                })
                .compression_level(match compression {
                    Compression::Stored => None,
                    Compression::Deflate => Some(3),
                })
                .large_file(bytes.len() as u64 >= u32::MAX as u64);
            zip.start_file(format!("{name}.npy"), options)
                .map_err(zerr)?;
            zip.write_all(&bytes).map_err(io)?;
        }
        let mut w = zip.finish().map_err(zerr)?;
        w.flush().map_err(io)
    }

    /// Reads a dataset written by [`Dataset::write`] (or by NumPy with the same arrays), checking the
    /// header (format, version, encoding version of this build, counts) and every array's type and shape.
    pub fn read(path: &Path) -> Result<Self, DatasetError> {
        let file = std::fs::File::open(path).map_err(|source| DatasetError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut zip = zip::ZipArchive::new(std::io::BufReader::new(file)).map_err(|source| {
            DatasetError::Zip {
                path: path.to_path_buf(),
                source,
            }
        })?;
        let (_, header_bytes) = array::<u8>(&mut zip, path, "header", None)?;
        let header: DatasetHeader =
            serde_json::from_slice(&header_bytes).map_err(|e| DatasetError::Header {
                path: path.to_path_buf(),
                problem: format!("not a vantage dataset header: {e}"),
            })?;
        check_header(&header).map_err(|problem| DatasetError::Header {
            path: path.to_path_buf(),
            problem,
        })?;
        let m = header.counts.rows;
        let mut read = |name: &str, width: Option<usize>| -> Result<Vec<f32>, DatasetError> {
            Ok(array::<f32>(&mut zip, path, name, Some((m, width)))?.1)
        };
        let cond = read("cond", Some(COND_LEN))?;
        let action = read("action", Some(ACTION_LEN))?;
        let gain = read("gain", None)?;
        let time_s = read("time_s", None)?;
        let robot_yaw = read("robot_yaw", None)?;
        let map25 = array::<u8>(&mut zip, path, "map25", Some((m, Some(MAP25_LEN))))?.1;
        let kind = array::<u8>(&mut zip, path, "kind", Some((m, None)))?.1;
        let map_id = array::<u32>(&mut zip, path, "map_id", Some((m, None)))?.1;
        let world_seed = array::<u32>(&mut zip, path, "world_seed", Some((m, None)))?.1;
        let ds = Self {
            header,
            cond,
            map25,
            action,
            gain,
            time_s,
            kind,
            map_id,
            world_seed,
            robot_yaw,
        };
        if let Some(bad) = ds.kind.iter().find(|&&k| k > 1) {
            return Err(DatasetError::Array {
                path: path.to_path_buf(),
                array: "kind".into(),
                problem: format!("value {bad}, expected 0 (chosen) or 1 (negative)"),
            });
        }
        let counted = ds.count_rows();
        if counted != ds.header.counts {
            return Err(DatasetError::Header {
                path: path.to_path_buf(),
                problem: format!(
                    "counts {:?} do not match the arrays {counted:?}",
                    ds.header.counts
                ),
            });
        }
        Ok(ds)
    }

    fn check_lengths(&self) -> Result<(), String> {
        let m = self.len();
        let cols = [
            ("cond", self.cond.len(), COND_LEN),
            ("map25", self.map25.len(), MAP25_LEN),
            ("action", self.action.len(), ACTION_LEN),
            ("time_s", self.time_s.len(), 1),
            ("kind", self.kind.len(), 1),
            ("map_id", self.map_id.len(), 1),
            ("world_seed", self.world_seed.len(), 1),
            ("robot_yaw", self.robot_yaw.len(), 1),
        ];
        for (name, len, width) in cols {
            if len != m * width {
                return Err(format!(
                    "column `{name}` has {len} values, {m} rows need {}",
                    m * width
                ));
            }
        }
        Ok(())
    }
}

fn check_header(h: &DatasetHeader) -> Result<(), String> {
    if h.format != DATASET_FORMAT {
        return Err(format!(
            "format `{}`, expected `{DATASET_FORMAT}`",
            h.format
        ));
    }
    if h.format_version != DATASET_FORMAT_VERSION {
        return Err(format!(
            "format version {}, this build reads {DATASET_FORMAT_VERSION}",
            h.format_version
        ));
    }
    if h.encoding_version != ENCODING_VERSION {
        return Err(format!(
            "encoded as `{}`, this build encodes as `{ENCODING_VERSION}`; regenerate the dataset",
            h.encoding_version
        ));
    }
    Ok(())
}

type Zip = zip::ZipArchive<std::io::BufReader<std::fs::File>>;

/// Reads array `name` and checks it holds `T` with shape `(rows,)` or `(rows, width)` when given.
fn array<T: Element>(
    zip: &mut Zip,
    path: &Path,
    name: &str,
    expect: Option<(usize, Option<usize>)>,
) -> Result<(Vec<usize>, Vec<T>), DatasetError> {
    let err = |problem: String| DatasetError::Array {
        path: path.to_path_buf(),
        array: name.to_string(),
        problem,
    };
    let mut entry = zip
        .by_name(&format!("{name}.npy"))
        .map_err(|e| err(format!("missing ({e})")))?;
    let size = entry.size();
    let bytes = vantage_learn::npz::read_entry(&mut entry, size)
        .map_err(|e| err(format!("cannot decompress: {e}")))?;
    let (shape, values) = npy::decode::<T>(&bytes).map_err(err)?;
    if let Some((rows, width)) = expect {
        let want: Vec<usize> = match width {
            Some(w) => vec![rows, w],
            None => vec![rows],
        };
        if shape != want {
            return Err(err(format!(
                "shape {shape:?}, expected {want:?} (the header counts {rows} rows)"
            )));
        }
    }
    Ok((shape, values))
}

/// Joins shards of one dataset (same config, same shard count, no shard twice) into one, rows in
/// world order, so that merging all shards gives exactly the single-run dataset.
pub fn merge(parts: Vec<Dataset>) -> Result<Dataset, DatasetError> {
    let Some(first) = parts.first() else {
        return Err(DatasetError::Merge("nothing to merge".into()));
    };
    let mut header = first.header.clone();
    let mut shards: Vec<u32> = Vec::new();
    let mut commands: Vec<String> = Vec::new();
    for p in &parts {
        let h = &p.header;
        if h.config != header.config || h.shard_count != header.shard_count {
            return Err(DatasetError::Merge(format!(
                "shard {:?} of {} was made with other settings than shard {:?} of {}",
                h.shards, h.shard_count, header.shards, header.shard_count
            )));
        }
        if h.encoding_version != header.encoding_version {
            return Err(DatasetError::Merge(
                "shards were encoded by different encoding versions".into(),
            ));
        }
        for &s in &h.shards {
            if shards.contains(&s) {
                return Err(DatasetError::Merge(format!("shard {s} is given twice")));
            }
            shards.push(s);
        }
        if !h.command.is_empty() && !commands.contains(&h.command) {
            commands.push(h.command.clone());
        }
    }
    shards.sort_unstable();
    // Order row blocks by map id (= world index × maps_per_world + k), keeping rows within a map.
    let mut blocks: Vec<(u32, usize, usize, usize)> = Vec::new(); // (map_id, part, start, end)
    for (pi, p) in parts.iter().enumerate() {
        let mut r = 0;
        while r < p.len() {
            let id = p.map_id[r];
            let start = r;
            while r < p.len() && p.map_id[r] == id {
                r += 1;
            }
            blocks.push((id, pi, start, r));
        }
    }
    blocks.sort_by_key(|b| (b.0, b.1));
    if let Some(w) = blocks.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(DatasetError::Merge(format!(
            "map id {} occurs in two places (overlapping shards?)",
            w[0].0
        )));
    }
    let total: usize = parts.iter().map(Dataset::len).sum();
    let mut out = Dataset {
        header: header.clone(),
        cond: Vec::with_capacity(total * COND_LEN),
        map25: Vec::with_capacity(total * MAP25_LEN),
        action: Vec::with_capacity(total * ACTION_LEN),
        gain: Vec::with_capacity(total),
        time_s: Vec::with_capacity(total),
        kind: Vec::with_capacity(total),
        map_id: Vec::with_capacity(total),
        world_seed: Vec::with_capacity(total),
        robot_yaw: Vec::with_capacity(total),
    };
    for &(_, pi, a, b) in &blocks {
        let p = &parts[pi];
        out.cond
            .extend_from_slice(&p.cond[a * COND_LEN..b * COND_LEN]);
        out.map25
            .extend_from_slice(&p.map25[a * MAP25_LEN..b * MAP25_LEN]);
        out.action
            .extend_from_slice(&p.action[a * ACTION_LEN..b * ACTION_LEN]);
        out.gain.extend_from_slice(&p.gain[a..b]);
        out.time_s.extend_from_slice(&p.time_s[a..b]);
        out.kind.extend_from_slice(&p.kind[a..b]);
        out.map_id.extend_from_slice(&p.map_id[a..b]);
        out.world_seed.extend_from_slice(&p.world_seed[a..b]);
        out.robot_yaw.extend_from_slice(&p.robot_yaw[a..b]);
    }
    let mut skipped: Vec<_> = parts
        .iter()
        .flat_map(|p| p.header.skipped.iter().cloned())
        .collect();
    skipped.sort_by_key(|s| s.world_seed);
    header.shards = shards;
    header.skipped = skipped;
    header.command = commands.join("; ");
    out.header = header;
    out.header.counts = out.count_rows();
    Ok(out)
}

/// Appends whole datasets (not shards of one) for training on all of them: rows in the given order,
/// map ids re-based so that they stay distinct, the first header kept with the others listed in
/// [`DatasetHeader::appended`]. All must have this build's format and encoding version.
pub fn concat(parts: Vec<Dataset>) -> Result<Dataset, DatasetError> {
    let mut parts = parts.into_iter();
    let Some(mut out) = parts.next() else {
        return Err(DatasetError::Merge("nothing to join".into()));
    };
    for p in parts {
        if p.header.encoding_version != out.header.encoding_version
            || p.header.format_version != out.header.format_version
        {
            return Err(DatasetError::Merge(format!(
                "cannot join datasets of format {} / encoding {} and format {} / encoding {}",
                out.header.format_version,
                out.header.encoding_version,
                p.header.format_version,
                p.header.encoding_version
            )));
        }
        let offset = out.map_id.iter().max().map_or(0, |&m| m + 1);
        let ids: Vec<u32> = p
            .map_id
            .iter()
            .map(|&m| {
                m.checked_add(offset).ok_or_else(|| {
                    DatasetError::Merge("joined map ids do not fit in 32 bits".into())
                })
            })
            .collect::<Result<_, _>>()?;
        out.cond.extend_from_slice(&p.cond);
        out.map25.extend_from_slice(&p.map25);
        out.action.extend_from_slice(&p.action);
        out.gain.extend_from_slice(&p.gain);
        out.time_s.extend_from_slice(&p.time_s);
        out.kind.extend_from_slice(&p.kind);
        out.map_id.extend(ids);
        out.world_seed.extend_from_slice(&p.world_seed);
        out.robot_yaw.extend_from_slice(&p.robot_yaw);
        let mut h = p.header;
        let nested = std::mem::take(&mut h.appended);
        out.header.appended.push(h);
        out.header.appended.extend(nested);
    }
    out.header.counts = out.count_rows();
    Ok(out)
}
