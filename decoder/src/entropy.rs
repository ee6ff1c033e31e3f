//! Entropy coding of quantized coefficients: a range coder (constriction) driven by static
//! per-context frequency tables that the stream transmits as integers. Both sides build the
//! coder's fixed-point model from those integers with [`fixed_point_frequencies`], so no float
//! ever enters the model (portable across platforms).
//!
//! Symbol mapping (spec: schema/README.md "Bitstream"): a value q ∈ ℤ becomes s = zigzag(q)
//! (0, −1, 1, −2, … → 0, 1, 2, 3, …). A context with alphabet size A codes s < A − 1 directly
//! and s ≥ A − 1 as the escape symbol A − 1 followed by x = s − (A − 1) + 1 as k = ⌊log₂ x⌋
//! (fixed model [`escape_length_frequencies`]) and then the k low bits of x (uniform, in chunks
//! of at most 16 bits, least significant chunk first).

use crate::DecodeError;
use constriction::stream::model::{ContiguousCategoricalEntropyModel, UniformModel};
use constriction::stream::queue::{DefaultRangeDecoder, DefaultRangeEncoder};
use constriction::stream::{Decode, Encode};

/// Fixed-point precision of the coder's probabilities (bits).
pub const PRECISION: usize = 16;
/// Transmitted counts of one table sum to at most this.
pub const TABLE_TOTAL: u32 = 4096;
/// Largest alphabet of one context, escape symbol included.
pub const MAX_ALPHABET: usize = 256;

type Model = ContiguousCategoricalEntropyModel<u32, Vec<u32>, PRECISION>;

pub fn zigzag(q: i32) -> u32 {
    ((q << 1) ^ (q >> 31)) as u32
}
pub fn unzigzag(s: u32) -> i32 {
    ((s >> 1) as i32) ^ -((s & 1) as i32)
}

/// Normalise transmitted counts to fixed-point frequencies summing to 2^PRECISION, every
/// symbol ≥ 1. Integer only: f_s = 1 + ⌊c_s · (2^P − A) / C⌋, then the remainder goes to the
/// first symbol of largest count.
pub fn fixed_point_frequencies(counts: &[u32]) -> Result<Vec<u32>, DecodeError> {
    let a = counts.len();
    if a == 0 || a > MAX_ALPHABET {
        return Err(DecodeError::BadCount {
            what: "alphabet size",
            value: a as u64,
            limit: MAX_ALPHABET as u64,
        });
    }
    let total: u64 = counts.iter().map(|&c| c as u64).sum();
    if total == 0 || total > TABLE_TOTAL as u64 {
        return Err(DecodeError::BadCount {
            what: "frequency table total",
            value: total,
            limit: TABLE_TOTAL as u64,
        });
    }
    let spare = (1u64 << PRECISION) - a as u64;
    let mut f: Vec<u32> = counts
        .iter()
        .map(|&c| 1 + (c as u64 * spare / total) as u32)
        .collect();
    let sum: u64 = f.iter().map(|&x| x as u64).sum();
    let mut top = 0;
    for (i, &c) in counts.iter().enumerate() {
        if c > counts[top] {
            top = i;
        }
    }
    f[top] += ((1u64 << PRECISION) - sum) as u32;
    Ok(f)
}

/// Scale a histogram to transmitted counts (sum ≤ TABLE_TOTAL, used symbols ≥ 1).
pub fn table_from_histogram(hist: &[u64]) -> Vec<u32> {
    let total: u64 = hist.iter().sum();
    if total == 0 {
        return vec![1];
    }
    let used = hist.iter().filter(|&&h| h > 0).count() as u64;
    let budget = TABLE_TOTAL as u64 - used;
    hist.iter()
        .map(|&h| {
            if h == 0 {
                0
            } else {
                1 + (h * budget / total) as u32
            }
        })
        .collect()
}

/// Fixed model of an escape's bit length k ∈ 0..=32: f_k = 2^(15−k) for 1 ≤ k < 15, 1 for
/// k ≥ 15, and f_0 = 2^15 − 16 so the total is 2^16 — about k + 1 bits, since escapes are
/// mostly just past the alphabet.
pub fn escape_length_frequencies() -> [u32; 33] {
    let mut f = [1u32; 33];
    for (k, x) in f.iter_mut().enumerate().take(15) {
        *x = 1 << (15 - k);
    }
    f[0] -= 16;
    debug_assert_eq!(f.iter().sum::<u32>(), 1 << PRECISION);
    f
}

fn escape_length_model() -> Model {
    Model::from_nonzero_fixed_point_probabilities(escape_length_frequencies(), false)
        .expect("fixed table sums to 2^16")
}

/// One context's coder model.
#[derive(Debug, Clone)]
pub struct ContextModel {
    model: Model,
    alphabet: u32,
}

impl ContextModel {
    pub fn from_counts(counts: &[u32]) -> Result<ContextModel, DecodeError> {
        let f = fixed_point_frequencies(counts)?;
        let model = Model::from_nonzero_fixed_point_probabilities(&f, false).map_err(|_| {
            DecodeError::BadValue {
                what: "frequency table",
                detail: "not normalisable".into(),
            }
        })?;
        Ok(ContextModel {
            model,
            alphabet: counts.len() as u32,
        })
    }
    pub fn alphabet(&self) -> u32 {
        self.alphabet
    }
}

/// Encoder side of the coefficient coder.
pub struct SymbolEncoder {
    coder: DefaultRangeEncoder,
    escape: Model,
}

impl Default for SymbolEncoder {
    fn default() -> Self {
        Self::new()
    }
}

impl SymbolEncoder {
    pub fn new() -> SymbolEncoder {
        SymbolEncoder {
            coder: DefaultRangeEncoder::new(),
            escape: escape_length_model(),
        }
    }
    pub fn encode(&mut self, q: i32, ctx: &ContextModel) {
        let s = zigzag(q);
        let esc = ctx.alphabet - 1;
        let sym = s.min(esc) as usize;
        self.coder
            .encode_symbol(sym, ctx.model.as_view())
            .expect("symbol inside alphabet");
        if s >= esc {
            let x = (s - esc) as u64 + 1;
            let k = 63 - x.leading_zeros();
            self.coder
                .encode_symbol(k as usize, self.escape.as_view())
                .expect("k < 33");
            let mut bits = x & ((1u64 << k) - 1);
            let mut left = k;
            while left > 0 {
                let c = left.min(16);
                let chunk = (bits & ((1 << c) - 1)) as usize;
                self.coder
                    .encode_symbol(chunk, UniformModel::<u32, PRECISION>::new(1usize << c))
                    .expect("chunk in range");
                bits >>= c;
                left -= c;
            }
        }
    }
    /// Finish; the words are written little-endian.
    pub fn finish(self) -> Vec<u8> {
        let words = self
            .coder
            .into_compressed()
            .expect("Vec backend cannot fail");
        words.iter().flat_map(|w| w.to_le_bytes()).collect()
    }
}

/// Decoder side of the coefficient coder.
pub struct SymbolDecoder {
    coder: DefaultRangeDecoder,
    escape: Model,
}

impl SymbolDecoder {
    /// `bytes` must be a whole number of little-endian 32-bit words.
    pub fn new(bytes: &[u8]) -> Result<SymbolDecoder, DecodeError> {
        if !bytes.len().is_multiple_of(4) {
            return Err(DecodeError::BadValue {
                what: "coded segment length",
                detail: format!("{} is not a multiple of 4", bytes.len()),
            });
        }
        let words: Vec<u32> = bytes
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let coder =
            DefaultRangeDecoder::from_compressed(words).map_err(|_| DecodeError::BadValue {
                what: "coded segment",
                detail: "cannot start range decoder".into(),
            })?;
        Ok(SymbolDecoder {
            coder,
            escape: escape_length_model(),
        })
    }
    pub fn decode(&mut self, ctx: &ContextModel) -> Result<i32, DecodeError> {
        let bad = |_| DecodeError::BadValue {
            what: "coded coefficient data",
            detail: "range decoder found invalid data".into(),
        };
        let sym = self.coder.decode_symbol(ctx.model.as_view()).map_err(bad)? as u32;
        let esc = ctx.alphabet - 1;
        if sym < esc {
            return Ok(unzigzag(sym));
        }
        let k = self
            .coder
            .decode_symbol(self.escape.as_view())
            .map_err(bad)? as u32;
        let mut x: u64 = 0;
        let mut shift = 0;
        while shift < k {
            let c = (k - shift).min(16);
            let chunk = self
                .coder
                .decode_symbol(UniformModel::<u32, PRECISION>::new(1usize << c))
                .map_err(bad)? as u64;
            x |= chunk << shift;
            shift += c;
        }
        x |= 1u64 << k;
        let s = (x - 1) + esc as u64;
        if s > u32::MAX as u64 {
            return Err(DecodeError::BadValue {
                what: "coded coefficient",
                detail: format!("escape value {s} out of range"),
            });
        }
        Ok(unzigzag(s as u32))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_length_model_sums_to_one() {
        let f = escape_length_frequencies();
        assert_eq!(f.iter().sum::<u32>(), 1 << PRECISION);
        assert_eq!(f[0], 32752);
        assert_eq!(f[1], 1 << 14);
        assert_eq!(f[32], 1);
    }

    #[test]
    fn zigzag_round_trip() {
        for q in [0, -1, 1, -2, 2, i32::MAX, i32::MIN, 12345, -9876] {
            assert_eq!(unzigzag(zigzag(q)), q);
        }
        assert_eq!(zigzag(-1), 1);
        assert_eq!(zigzag(1), 2);
    }

    #[test]
    fn frequencies_normalise_exactly() {
        let f = fixed_point_frequencies(&[10, 0, 3, 4000]).unwrap();
        assert_eq!(f.iter().sum::<u32>(), 1 << PRECISION);
        assert!(f.iter().all(|&x| x >= 1));
        assert!(fixed_point_frequencies(&[]).is_err());
        assert!(fixed_point_frequencies(&[0, 0]).is_err());
        assert!(fixed_point_frequencies(&[4096, 1]).is_err());
    }

    #[test]
    fn round_trip_with_escapes() {
        let values: Vec<i32> = (0..5000)
            .map(|i| ((i * 7919) % 23) - 11)
            .chain([1000, -70000, i32::MAX, i32::MIN])
            .collect();
        let mut hist = vec![0u64; 16];
        for &v in &values {
            hist[(zigzag(v) as usize).min(15)] += 1;
        }
        let ctx = ContextModel::from_counts(&table_from_histogram(&hist)).unwrap();
        let mut enc = SymbolEncoder::new();
        for &v in &values {
            enc.encode(v, &ctx);
        }
        let bytes = enc.finish();
        let mut dec = SymbolDecoder::new(&bytes).unwrap();
        for &v in &values {
            assert_eq!(dec.decode(&ctx).unwrap(), v);
        }
    }

    #[test]
    fn garbage_does_not_panic() {
        let ctx = ContextModel::from_counts(&[5, 3, 1]).unwrap();
        let mut dec = SymbolDecoder::new(&[0xff; 8]).unwrap();
        for _ in 0..100 {
            let _ = dec.decode(&ctx);
        }
        assert!(SymbolDecoder::new(&[1, 2, 3]).is_err());
    }
}
