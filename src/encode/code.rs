//! Entropy coding of a whole clip: per-context histograms → transmitted integer tables →
//! range-coded segments (one per refresh group, so a decoder can start at any refresh frame).

use sac_decoder::bitstream::Writer;
use sac_decoder::entropy::{
    table_from_histogram, zigzag, ContextModel, SymbolEncoder, MAX_ALPHABET,
};
use sac_decoder::reconstruct::FrameData;
use sac_decoder::stream::{
    rigid_residuals, segment_starts, write_corrections, StreamHeader, MAX_REFERENCE_DISTANCE,
    RIGID_CONTEXTS,
};

/// Bit accounting of one coded clip.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CodeStats {
    /// Range-coded coefficient payload, bits (all segments).
    pub coefficient_bits: u64,
    /// Empirical entropy of the coefficient symbols under the transmitted contexts, bits
    /// (Σ −log₂ of each symbol's relative frequency in its context; escapes add their length
    /// symbol's empirical entropy over all escapes and their raw bits).
    pub entropy_bits: f64,
    /// Frequency tables in the header, bits.
    pub table_bits: u64,
    /// Side information, bits: the range-coded component rotations and centroids and the
    /// residual layer's corrections, with their segments' length fields.
    pub side_bits: u64,
    /// The trajectory residual layer with its length field, bits (0 without one).
    pub trajectory_bits: u64,
    /// The whole stream, bits.
    pub stream_bits: u64,
}

/// Pick a context's alphabet size A (escape = A − 1) for its histogram of zigzag symbols, to
/// minimise estimated table + data + escape bits. Also used by the benchmark's PCA baselines,
/// so both codecs code their integers the same way.
pub fn choose_alphabet(hist: &[u64]) -> usize {
    let total: u64 = hist.iter().sum();
    if total == 0 {
        return 1;
    }
    let max_s = hist.iter().rposition(|&h| h > 0).unwrap_or(0);
    // only the occupied symbols cost anything: sparse histograms of large symbols (coarse
    // meshes, fine steps) would otherwise make this alphabet × largest-symbol work
    let occupied: Vec<(usize, u64)> = hist
        .iter()
        .enumerate()
        .filter(|(_, &h)| h > 0)
        .map(|(s, &h)| (s, h))
        .collect();
    let mut best = (f64::INFINITY, 1);
    let upper = (max_s + 2).min(MAX_ALPHABET);
    for a in 1..=upper {
        let esc: u64 = hist[a - 1..].iter().sum();
        let mut bits = 0.0;
        for &h in &hist[..a - 1] {
            if h > 0 {
                bits += h as f64 * (total as f64 / h as f64).log2() + 10.0;
            } else {
                bits += 1.0 + 8.0;
            }
        }
        if esc > 0 {
            bits += esc as f64 * (total as f64 / esc as f64).log2() + 10.0;
            let first = occupied.partition_point(|&(s, _)| s < a - 1);
            for &(s, h) in &occupied[first..] {
                // Elias-gamma-like escape payload: 2·⌊log₂ x⌋ + 1 bits for x = s − (A − 1) + 1
                let x = (s - (a - 1)) as u64 + 1;
                bits += h as f64 * (2 * x.ilog2() + 1) as f64;
            }
        }
        if bits < best.0 {
            best = (bits, a);
        }
    }
    best.1
}

/// The rigid side information's symbols of every frame ([`rigid_residuals`]: each value
/// against its prediction from the frames before it in its segment, and against its
/// reference component's residual where `references` gives one).
fn rigid_symbols(
    frames: &[FrameData],
    starts: &[usize],
    frame_count: usize,
    references: &[[u32; 2]],
) -> Vec<(Vec<i32>, Vec<i32>)> {
    let mut out = Vec::with_capacity(frames.len());
    for (s, &first) in starts.iter().enumerate() {
        let end = starts.get(s + 1).copied().unwrap_or(frame_count);
        let seg = &frames[first - 1..end - 1];
        for (j, fd) in seg.iter().enumerate() {
            let last = j.checked_sub(1).map(|k| &seg[k]);
            let before = j.checked_sub(2).map(|k| &seg[k]);
            out.push(rigid_residuals(fd, last, before, references));
        }
    }
    out
}

/// Per component the references [`StreamHeader::rigid_references`] codes the rigid residuals
/// with: for rotations and centroids separately, the earlier component (at most
/// [`MAX_REFERENCE_DISTANCE`] back) against whose temporal residuals the component's own
/// cost least over the clip, when that is less than coding them alone by more than the
/// reference's own header bits. The cost of a value x stands in for its entropy:
/// 2·⌊log₂(|x| + 1)⌋ + 1 bits (Elias gamma), which, unlike |x|, does not let a few large
/// values outweigh many small ones. Empty when no component gains (a one-component mesh).
pub fn choose_rigid_references(header: &StreamHeader, frames: &[FrameData]) -> Vec<[u32; 2]> {
    let comps = frames.first().map_or(0, |f| f.rotations.len());
    if comps < 2 {
        return Vec::new();
    }
    let starts = segment_starts(header.frame_count as usize, header.quant.refresh_interval);
    let residuals = rigid_symbols(frames, &starts, header.frame_count as usize, &[]);
    let mut refs = vec![[0u32; 2]; comps];
    for g in 0..2 {
        let cost = |c: usize, p: Option<usize>| -> i64 {
            residuals
                .iter()
                .map(|r| {
                    let v = if g == 0 { &r.0 } else { &r.1 };
                    (0..3)
                        .map(|d| {
                            let x = v[3 * c + d] as i64 - p.map_or(0, |p| v[3 * p + d] as i64);
                            2 * (63 - (x.unsigned_abs() + 1).leading_zeros() as i64) + 1
                        })
                        .sum::<i64>()
                })
                .sum()
        };
        for (c, r) in refs.iter_mut().enumerate() {
            // a reference costs about a byte of header
            let mut best = (cost(c, None) - 8, 0u32);
            for p in c.saturating_sub(MAX_REFERENCE_DISTANCE)..c {
                let k = cost(c, Some(p));
                if k < best.0 {
                    best = (k, p as u32 + 1);
                }
            }
            r[g] = best.1;
        }
    }
    if refs.iter().all(|r| r == &[0, 0]) {
        Vec::new()
    } else {
        refs
    }
}

/// Count the zigzag symbol of `q` in histogram `h`, symbols above `max_symbol` lumped into it
/// (they all escape: the alphabet is at most [`MAX_ALPHABET`]).
pub fn count_symbol(h: &mut Vec<u64>, q: i32, max_symbol: usize) {
    let s = (zigzag(q) as usize).min(max_symbol);
    if h.len() <= s {
        h.resize(s + 1, 0);
    }
    h[s] += 1;
}

/// A context's transmitted frequency table from its histogram of zigzag symbols: the alphabet
/// [`choose_alphabet`] picks, every symbol from the escape on folded into the escape. Returns
/// the folded histogram and the table. The SAC stream and the PCA layer build theirs so.
pub fn table_for(h: &[u64]) -> (Vec<u64>, Vec<u32>) {
    let a = choose_alphabet(h).max(1);
    let mut folded = vec![0u64; a];
    for (s, &x) in h.iter().enumerate() {
        folded[s.min(a - 1)] += x;
    }
    let table = table_from_histogram(&folded);
    (folded, table)
}

/// Write `tables` as they are transmitted: each one's length, then its entries (varints).
pub fn write_tables(w: &mut Writer, tables: &[Vec<u32>]) {
    for t in tables {
        w.varint(t.len() as u32);
        for &c in t {
            w.varint(c);
        }
    }
}

/// The complete stream of `header` and `frames`; with `rigid_references`, also coded with the
/// rigid references [`choose_rigid_references`] picks, and that stream kept if it is smaller
/// (the choice only estimates the entropy).
pub fn write_clip(
    mut header: StreamHeader,
    frames: &[FrameData],
    rigid_references: bool,
) -> (Vec<u8>, CodeStats) {
    let (bytes, stats) = write_stream(&mut header, frames);
    if rigid_references {
        header.rigid_references = choose_rigid_references(&header, frames);
        if !header.rigid_references.is_empty() {
            let (b, s) = write_stream(&mut header, frames);
            if b.len() < bytes.len() {
                return (b, s);
            }
        }
    }
    (bytes, stats)
}

/// Per context, the histogram of its zigzag symbols over the clip: the coefficient contexts,
/// then [`RIGID_CONTEXTS`] for the rigid rotations and centroids (`rigid`: their symbols).
fn histograms(
    header: &StreamHeader,
    frames: &[FrameData],
    rigid: &[(Vec<i32>, Vec<i32>)],
) -> Vec<Vec<u64>> {
    let contexts = header.contexts();
    let nctx = header.band_starts.len() * sac_decoder::reconstruct::FUNCTIONS;
    // the tail above the largest alphabet is lumped
    let max_symbol = (1 << 16) - 1;
    let mut hist = vec![vec![0u64; 0]; nctx + RIGID_CONTEXTS];
    for (fd, (rot, cen)) in frames.iter().zip(rigid) {
        for (q, &c) in fd.coeffs.iter().zip(&contexts) {
            count_symbol(&mut hist[c as usize], *q, max_symbol);
        }
        for &q in rot {
            count_symbol(&mut hist[nctx], q, max_symbol);
        }
        for &q in cen {
            count_symbol(&mut hist[nctx + 1], q, max_symbol);
        }
    }
    hist
}

/// Fill `header.tables` from the histograms `hist` (the first `nctx` the coefficients'); the
/// context models they give, and the empirical entropy of the coefficient symbols in bits
/// ([`CodeStats::entropy_bits`]).
fn build_models(
    header: &mut StreamHeader,
    hist: &[Vec<u64>],
    nctx: usize,
) -> (Vec<ContextModel>, f64) {
    let mut entropy_bits = 0.0;
    // escape lengths k are symbols the coder codes too (with one fixed model): their empirical
    // entropy is part of the ideal cost, as are the k raw bits that follow each
    let mut k_hist = [0u64; 33];
    let mut models = Vec::with_capacity(nctx);
    header.tables.clear();
    for (ci, h) in hist.iter().enumerate() {
        let (folded, table) = table_for(h);
        let a = folded.len();
        let total: u64 = folded.iter().sum();
        // the coded/entropy ratio is the coefficients' (the rigid symbols have their own coder)
        for (s, &x) in folded.iter().enumerate().filter(|_| ci < nctx) {
            if x > 0 {
                entropy_bits += x as f64 * (total as f64 / x as f64).log2();
            }
            if s == a - 1 {
                for (t, &y) in h.iter().enumerate().skip(a - 1) {
                    let v = (t - (a - 1)) as u64 + 1;
                    let k = 63 - v.leading_zeros() as usize;
                    entropy_bits += y as f64 * k as f64;
                    k_hist[k] += y;
                }
            }
        }
        models.push(ContextModel::from_counts(&table).expect("encoder tables are valid"));
        header.tables.push(table);
    }
    let escapes: u64 = k_hist.iter().sum();
    for &c in &k_hist {
        if c > 0 {
            entropy_bits += c as f64 * (escapes as f64 / c as f64).log2();
        }
    }
    (models, entropy_bits)
}

/// One segment of the stream: frames `frames` (with their rigid symbols `rigid`) coded with
/// `models`. Returns its bytes, its coefficient bits and its side-information bits.
fn write_segment(
    frames: &[FrameData],
    rigid: &[(Vec<i32>, Vec<i32>)],
    contexts: &[u16],
    models: &[ContextModel],
    nctx: usize,
) -> (Vec<u8>, u64, u64) {
    let mut side = Writer::default();
    let mut rigid_enc = SymbolEncoder::new();
    let mut enc = SymbolEncoder::new();
    for (fd, (rot, cen)) in frames.iter().zip(rigid) {
        for &q in rot {
            rigid_enc.encode(q, &models[nctx]);
        }
        for &q in cen {
            rigid_enc.encode(q, &models[nctx + 1]);
        }
        write_corrections(&mut side, fd);
        for (q, &c) in fd.coeffs.iter().zip(contexts) {
            enc.encode(*q, &models[c as usize]);
        }
    }
    let coded = enc.finish();
    let rigid_bytes = rigid_enc.finish();
    let mut seg = Writer::default();
    seg.varint(side.bytes.len() as u32);
    seg.bytes(&side.bytes);
    seg.varint(rigid_bytes.len() as u32);
    seg.bytes(&rigid_bytes);
    let side_bits = (seg.bytes.len() * 8) as u64;
    seg.bytes(&coded);
    (seg.bytes, coded.len() as u64 * 8, side_bits)
}

/// Fill `header.tables` from the frames and write the complete stream.
pub fn write_stream(header: &mut StreamHeader, frames: &[FrameData]) -> (Vec<u8>, CodeStats) {
    let nctx = header.band_starts.len() * sac_decoder::reconstruct::FUNCTIONS;
    let frame_count = header.frame_count as usize;
    let starts = segment_starts(frame_count, header.quant.refresh_interval);
    let rigid = rigid_symbols(frames, &starts, frame_count, &header.rigid_references);
    let hist = histograms(header, frames, &rigid);
    let (models, entropy_bits) = build_models(header, &hist, nctx);

    let mut hw = Writer::default();
    header.write(&mut hw);
    let mut tw = Writer::default();
    write_tables(&mut tw, &header.tables);
    let table_bits = tw.bytes.len() as u64 * 8;

    let contexts = header.contexts();
    let mut segments = Vec::with_capacity(starts.len());
    let (mut coefficient_bits, mut side_bits) = (0u64, 0u64);
    for (s, &first) in starts.iter().enumerate() {
        let end = starts.get(s + 1).copied().unwrap_or(frame_count);
        let range = first - 1..end - 1;
        let (seg, coef, side) = write_segment(
            &frames[range.clone()],
            &rigid[range],
            &contexts,
            &models,
            nctx,
        );
        coefficient_bits += coef;
        side_bits += side;
        segments.push(seg);
    }
    hw.u32(segments.len() as u32);
    for s in &segments {
        hw.u32(s.len() as u32);
    }
    for s in &segments {
        hw.bytes(s);
    }
    let stats = CodeStats {
        coefficient_bits,
        entropy_bits,
        table_bits,
        side_bits,
        trajectory_bits: 0,
        stream_bits: hw.bytes.len() as u64 * 8,
    };
    (hw.bytes, stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alphabet_covers_what_pays_and_escapes_a_rare_tail() {
        assert_eq!(choose_alphabet(&[]), 1);
        assert_eq!(choose_alphabet(&[0, 0]), 1);
        // three frequent symbols: coded directly, the unused escape costs one table entry
        assert_eq!(choose_alphabet(&[1000, 500, 300]), 4);
        // one huge outlier symbol far out: cheaper through the escape than a 200-entry table
        let mut h = vec![0u64; 201];
        h[0] = 5000;
        h[1] = 2000;
        h[200] = 1;
        let a = choose_alphabet(&h);
        assert!((2..=4).contains(&a), "alphabet {a}");
    }
}
