//! A small deterministic mutator (libFuzzer's usual moves, without coverage feedback): what the CI
//! replay feeds the targets beside the seeds.

/// SplitMix64: a tiny, fast, seedable generator (the mutations must not depend on a crate's
/// version to stay reproducible).
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n` > 0; 0 for `n` = 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next_u64() % n as u64) as usize
        }
    }
}

/// Integers that break size arithmetic, little-endian at every width a decoder reads.
const INTERESTING: [u64; 12] = [
    0,
    1,
    0x7f,
    0x80,
    0xff,
    0xffff,
    0x7fff_ffff,
    0xffff_fff0,
    0xffff_ffff,
    0x1_0000_0000,
    0x7fff_ffff_ffff_ffff,
    u64::MAX,
];

/// Numbers as text, for the text formats (YAML, TOML, JSON, PGM headers, `.npy` shapes).
const INTERESTING_TEXT: [&str; 12] = [
    "0",
    "-1",
    "4000000000",
    "18446744073709551615",
    "18446744073709551616",
    "1e308",
    "nan",
    "inf",
    "-0.0",
    "65536",
    "\"\"",
    "[]",
];

/// Writes into `out` a mutation of `seed` (1–4 stacked moves: bit flips, interesting integers and
/// numbers, byte insertions and deletions, chunk copies, a splice with `other`).
pub fn mutate(seed: &[u8], other: &[u8], rng: &mut Rng, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(seed);
    for _ in 0..1 + rng.below(4) {
        let len = out.len();
        match rng.below(9) {
            0 if len > 0 => {
                let i = rng.below(len);
                out[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                out[i] = rng.next_u64() as u8;
            }
            2 => {
                let v = INTERESTING[rng.below(INTERESTING.len())];
                let width = [1usize, 2, 4, 8][rng.below(4)];
                let bytes = &v.to_le_bytes()[..width];
                if len >= width {
                    let i = rng.below(len - width + 1);
                    out[i..i + width].copy_from_slice(bytes);
                } else {
                    out.extend_from_slice(bytes);
                }
            }
            3 => {
                // Replace a run of digits (or insert at a random place) with an interesting number.
                let text = INTERESTING_TEXT[rng.below(INTERESTING_TEXT.len())].as_bytes();
                let digits: Vec<usize> = (0..len).filter(|&i| out[i].is_ascii_digit()).collect();
                let (a, b) = if digits.is_empty() {
                    let i = rng.below(len + 1);
                    (i, i)
                } else {
                    let a = digits[rng.below(digits.len())];
                    let mut b = a;
                    while b < len && (out[b].is_ascii_digit() || out[b] == b'.') {
                        b += 1;
                    }
                    (a, b)
                };
                out.splice(a..b, text.iter().copied());
            }
            4 if len > 0 => {
                let a = rng.below(len);
                let b = (a + 1 + rng.below(16)).min(len);
                out.drain(a..b);
            }
            5 => {
                let i = rng.below(len + 1);
                let n = 1 + rng.below(8);
                let fill: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
                out.splice(i..i, fill);
            }
            6 if len > 1 => {
                // Copy a chunk of the input over another place.
                let a = rng.below(len);
                let n = 1 + rng.below((len - a).min(64));
                let chunk = out[a..a + n].to_vec();
                let b = rng.below(len);
                let end = (b + n).min(len);
                out[b..end].copy_from_slice(&chunk[..end - b]);
            }
            7 if !other.is_empty() => {
                // Splice: a prefix of this input, a suffix of the other.
                let a = rng.below(len + 1);
                let b = rng.below(other.len());
                out.truncate(a);
                out.extend_from_slice(&other[b..]);
            }
            _ => {
                // Truncate: decoders meet cut-off files most often.
                let a = rng.below(len + 1);
                out.truncate(a);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mutations_are_deterministic_per_seed_and_change_the_input() {
        let seed = b"P5\n4 4\n255\n0123456789abcdef".to_vec();
        let run = |s: u64| {
            let mut rng = Rng::new(s);
            let mut out = Vec::new();
            (0..200)
                .map(|_| {
                    mutate(&seed, b"other", &mut rng, &mut out);
                    out.clone()
                })
                .collect::<Vec<_>>()
        };
        let a = run(1);
        assert_eq!(a, run(1));
        assert_ne!(a, run(2));
        let changed = a.iter().filter(|m| **m != seed).count();
        assert!(changed > 180, "{changed} of 200 changed");
        let distinct: std::collections::BTreeSet<_> = a.iter().collect();
        assert!(distinct.len() > 150, "{} distinct", distinct.len());
    }
}
