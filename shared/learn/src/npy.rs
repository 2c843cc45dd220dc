//! The `.npy` format (NumPy's array file): the one reader and writer of the project, for the
//! datasets (`vantage-train`) and the published weights ([`crate::npz`]).
//!
//! * Writing: version 1.0, little-endian `<f4` (f32), `|u1` (u8) and `<u4` (u32) arrays in C order;
//!   the header is NumPy's own dictionary literal, padded with spaces so the data starts on a
//!   64-byte boundary, so `numpy.load` reads the files as they are.
//! * Reading: versions 1–3, C order; [`decode`] for an array that must hold one element type,
//!   [`parse_npy`] for whatever numeric type a file holds (`<f4`, `<f8`, `<i4`, `<i8`, `|u1`,
//!   `<u4`). Every size is checked before anything is allocated.

/// The element type of an array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// `<f4`
    F32,
    /// `<f8`
    F64,
    /// `<i4`
    I32,
    /// `<i8`
    I64,
    /// `|u1`
    U8,
    /// `<u4`
    U32,
}

impl Dtype {
    /// NumPy's `descr` string.
    pub fn descr(self) -> &'static str {
        match self {
            Self::F32 => "<f4",
            Self::F64 => "<f8",
            Self::I32 => "<i4",
            Self::I64 => "<i8",
            Self::U8 => "|u1",
            Self::U32 => "<u4",
        }
    }

    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Self::F32 | Self::U32 | Self::I32 => 4,
            Self::F64 | Self::I64 => 8,
            Self::U8 => 1,
        }
    }

    fn from_descr(s: &str) -> Option<Self> {
        match s {
            "<f4" => Some(Self::F32),
            "<f8" => Some(Self::F64),
            "<i4" => Some(Self::I32),
            "<i8" => Some(Self::I64),
            "|u1" | "<u1" => Some(Self::U8),
            "<u4" => Some(Self::U32),
            _ => None,
        }
    }
}

const MAGIC: &[u8] = b"\x93NUMPY";

/// The `.npy` header (magic, version 1.0, padded dictionary) for an array of `dtype` and `shape`.
pub fn header(dtype: Dtype, shape: &[usize]) -> Vec<u8> {
    let dims = match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {dims}, }}",
        dtype.descr()
    );
    // magic (6) + version (2) + length (2) + dict + '\n' must be a multiple of 64.
    let unpadded = 10 + dict.len() + 1;
    dict.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    dict.push('\n');
    let mut out = Vec::with_capacity(10 + dict.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    // The dictionary of a few shapes is far below 64 KiB.
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

/// Values that can be stored as an `.npy` array.
pub trait Element: Copy {
    /// The element type.
    const DTYPE: Dtype;
    /// Appends the little-endian bytes of `values`.
    fn extend_le(values: &[Self], out: &mut Vec<u8>);
    /// Decodes little-endian bytes (`bytes.len()` is a multiple of the element size).
    fn from_le(bytes: &[u8]) -> Vec<Self>;
}

impl Element for f32 {
    const DTYPE: Dtype = Dtype::F32;
    fn extend_le(values: &[Self], out: &mut Vec<u8>) {
        out.reserve(values.len() * 4);
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    fn from_le(bytes: &[u8]) -> Vec<Self> {
        bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    }
}

impl Element for u32 {
    const DTYPE: Dtype = Dtype::U32;
    fn extend_le(values: &[Self], out: &mut Vec<u8>) {
        out.reserve(values.len() * 4);
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    fn from_le(bytes: &[u8]) -> Vec<Self> {
        bytes
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    }
}

impl Element for u8 {
    const DTYPE: Dtype = Dtype::U8;
    fn extend_le(values: &[Self], out: &mut Vec<u8>) {
        out.extend_from_slice(values);
    }
    fn from_le(bytes: &[u8]) -> Vec<Self> {
        bytes.to_vec()
    }
}

/// The complete `.npy` file of `values` with `shape` (C order; the product of `shape` must equal
/// `values.len()`, which the callers guarantee).
pub fn encode<T: Element>(values: &[T], shape: &[usize]) -> Vec<u8> {
    let mut out = header(T::DTYPE, shape);
    T::extend_le(values, &mut out);
    out
}

/// The parts of an `.npy` file: element type, shape (C order) and the data bytes, whose length
/// has been checked against the shape.
fn read_parts(bytes: &[u8]) -> Result<(Dtype, Vec<usize>, &[u8]), String> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not an .npy file (bad magic)".into());
    }
    let (header_len, start): (usize, usize) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        2 | 3 => return Err("truncated .npy header".into()),
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let dict_end = start
        .checked_add(header_len)
        .filter(|&e| e <= bytes.len())
        .ok_or("truncated .npy header")?;
    let dict = std::str::from_utf8(&bytes[start..dict_end]).map_err(|_| "header is not UTF-8")?;
    let descr = quoted_value(dict, "descr").ok_or("header has no 'descr'")?;
    let dtype = Dtype::from_descr(descr).ok_or_else(|| {
        format!("unsupported dtype '{descr}' (need little-endian f4, f8, i4, i8, u1 or u4)")
    })?;
    match raw_value(dict, "fortran_order") {
        Some(v) if v.starts_with("False") => {}
        Some(_) => return Err("Fortran-order arrays are not supported".into()),
        None => return Err("header has no 'fortran_order'".into()),
    }
    let shape = parse_shape(dict).ok_or("header has no readable 'shape'")?;
    let count = shape
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or("shape overflows")?;
    let data = &bytes[dict_end..];
    let need = count.checked_mul(dtype.size()).ok_or("shape overflows")?;
    if data.len() != need {
        return Err(format!(
            "shape {shape:?} of {descr} needs {need} data bytes, the entry has {}",
            data.len()
        ));
    }
    Ok((dtype, shape, data))
}

/// Parses an `.npy` file that must hold `T` values; returns the shape and the values.
pub fn decode<T: Element>(bytes: &[u8]) -> Result<(Vec<usize>, Vec<T>), String> {
    let (dtype, shape, data) = read_parts(bytes)?;
    if dtype != T::DTYPE {
        return Err(format!(
            "element type '{}', expected '{}'",
            dtype.descr(),
            T::DTYPE.descr()
        ));
    }
    Ok((shape, T::from_le(data)))
}

/// The element values of one array, in the file's own type (integers widened).
#[derive(Clone, Debug, PartialEq)]
pub enum NpyData {
    /// `<f4`
    F32(Vec<f32>),
    /// `<f8`
    F64(Vec<f64>),
    /// `<i4`, `<i8`, `|u1` or `<u4` (widened)
    I64(Vec<i64>),
}

/// One array of any numeric type: shape (C order) and values.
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

/// Parses one `.npy` file of any supported numeric type.
pub fn parse_npy(bytes: &[u8]) -> Result<NpyArray, String> {
    let (dtype, shape, data) = read_parts(bytes)?;
    let data = match dtype {
        Dtype::F32 => NpyData::F32(<f32 as Element>::from_le(data)),
        Dtype::F64 => NpyData::F64(
            data.chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect(),
        ),
        Dtype::I32 => NpyData::I64(
            data.chunks_exact(4)
                .map(|c| i64::from(i32::from_le_bytes([c[0], c[1], c[2], c[3]])))
                .collect(),
        ),
        Dtype::I64 => NpyData::I64(
            data.chunks_exact(8)
                .map(|c| i64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect(),
        ),
        Dtype::U8 => NpyData::I64(data.iter().map(|&b| i64::from(b)).collect()),
        Dtype::U32 => NpyData::I64(
            <u32 as Element>::from_le(data)
                .into_iter()
                .map(i64::from)
                .collect(),
        ),
    };
    Ok(NpyArray { shape, data })
}

fn raw_value<'a>(dict: &'a str, key: &str) -> Option<&'a str> {
    let at = dict.find(&format!("'{key}'"))?;
    let rest = &dict[at + key.len() + 2..];
    let colon = rest.find(':')?;
    Some(rest[colon + 1..].trim_start())
}

fn quoted_value<'a>(dict: &'a str, key: &str) -> Option<&'a str> {
    let v = raw_value(dict, key)?;
    let v = v.strip_prefix('\'')?;
    Some(&v[..v.find('\'')?])
}

fn parse_shape(dict: &str) -> Option<Vec<usize>> {
    let v = raw_value(dict, "shape")?.strip_prefix('(')?;
    let inner = &v[..v.find(')')?];
    inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_are_aligned_and_round_trip() {
        for shape in [vec![3usize, 200], vec![7], vec![0, 625]] {
            let n: usize = shape.iter().product();
            let values: Vec<f32> = (0..n).map(|i| i as f32 * 0.5).collect();
            let bytes = encode(&values, &shape);
            let h = header(Dtype::F32, &shape);
            assert_eq!(h.len() % 64, 0);
            assert_eq!(h.last(), Some(&b'\n'));
            let (s, back) = decode::<f32>(&bytes).expect("decodes");
            assert_eq!(s, shape);
            assert_eq!(back, values);
        }
        let (s, v) = decode::<u32>(&encode(&[1u32, 2, 3], &[3])).expect("decodes");
        assert_eq!((s, v), (vec![3], vec![1, 2, 3]));
    }

    #[test]
    fn wrong_type_or_size_is_refused() {
        let bytes = encode(&[1u8, 2, 3], &[3]);
        let e = decode::<f32>(&bytes).expect_err("u8 is not f32");
        assert!(e.contains("expected '<f4'"), "{e}");
        let mut short = encode(&[1.0f32, 2.0], &[2]);
        short.pop();
        let e = decode::<f32>(&short).expect_err("truncated");
        assert!(e.contains("needs 8 data bytes"), "{e}");
        assert!(decode::<u8>(b"hello world").is_err());
    }

    /// An `.npy` of `descr` and `shape` (as written in the header) followed by `payload`.
    fn raw(descr: &str, shape: &str, payload: &[u8]) -> Vec<u8> {
        let dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}\n");
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&[1, 0]);
        out.extend_from_slice(&u16::try_from(dict.len()).expect("short").to_le_bytes());
        out.extend_from_slice(dict.as_bytes());
        out.extend_from_slice(payload);
        out
    }

    #[test]
    fn shapes_from_the_header_are_checked_before_anything_is_allocated() {
        // The product of the dimensions overflows usize.
        let e = parse_npy(&raw("<f4", "(4294967296, 4294967296)", &[])).expect_err("overflow");
        assert!(e.contains("shape overflows"), "{e}");
        // The element count fits, its byte size does not.
        let e = parse_npy(&raw("<f8", &format!("({},)", usize::MAX / 4), &[])).expect_err("bytes");
        assert!(e.contains("shape overflows"), "{e}");
        // A huge but representable shape is compared with the bytes present, not allocated.
        let e = parse_npy(&raw("<f4", "(1000000000, 1000)", &[0; 16])).expect_err("short");
        assert!(
            e.contains("needs 4000000000000 data bytes, the entry has 16"),
            "{e}"
        );
        // A zero dimension holds nothing, whatever the others say.
        let a = parse_npy(&raw("<f4", "(0, 18446744073709551615)", &[])).expect("empty");
        assert_eq!(a.to_f32(), Vec::<f32>::new());
        // Header lengths past the end of the file, and versions 2/3 with their 4-byte length.
        let mut cut = raw("<f4", "(1,)", &[0; 4]);
        cut[8] = 0xff;
        cut[9] = 0xff;
        assert!(parse_npy(&cut).expect_err("cut").contains("truncated"));
        let mut v2 = b"\x93NUMPY\x02\x00\xff\xff\xff\xff".to_vec();
        v2.extend_from_slice(b"{}");
        assert!(parse_npy(&v2).expect_err("v2").contains("truncated"));
        assert!(parse_npy(b"\x93NUMPY\x02\x00\x00").is_err());
        // A dimension that is not a number, or negative.
        assert!(parse_npy(&raw("<f4", "(-1,)", &[])).is_err());
    }
}
