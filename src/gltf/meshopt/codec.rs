//! meshoptimizer's encoders as `EXT_meshopt_compression` uses them: the vertex codec at format
//! version 0 (the only one the extension allows; the library's default is 1) and the index
//! codecs at version 1 (`TRIANGLES` and `INDICES`). The decode side, which the SAC decoder also
//! needs, is [`sac_decoder::gltf::meshopt`].
//!
//! The vertex codec works on elements of any multiple of 4 bytes up to 256 (the bufferView's
//! stride), known only at run time, so it is called through the library's C interface; every
//! call checks the sizes it passes first.

use meshopt::ffi;
pub use sac_decoder::gltf::meshopt::{decode_indices, decode_vertices, Filter, MAX_STRIDE};

/// `count` elements of `stride` bytes (a multiple of 4, at most [`MAX_STRIDE`]) coded with the
/// vertex codec at version 0. `data` holds exactly `count × stride` bytes.
pub fn encode_vertices(data: &[u8], stride: usize) -> Result<Vec<u8>, String> {
    if stride == 0
        || !stride.is_multiple_of(4)
        || stride > MAX_STRIDE
        || !data.len().is_multiple_of(stride)
    {
        return Err(format!(
            "vertex codec: {} bytes are not elements of a stride of {stride} (a multiple of 4, at most {MAX_STRIDE})",
            data.len()
        ));
    }
    let count = data.len() / stride;
    // SAFETY: meshopt_encodeVertexBufferBound only computes a size.
    let bound = unsafe { ffi::meshopt_encodeVertexBufferBound(count, stride) };
    let mut out = vec![0u8; bound];
    // SAFETY: `data` holds `count × stride` bytes (checked above), `out` holds `bound` bytes,
    // the size the library asks for; the stride is a multiple of 4 in (0, 256] as it requires.
    // Level 2 is the library's default; version 0 ignores the level.
    let size = unsafe {
        ffi::meshopt_encodeVertexBufferLevel(
            out.as_mut_ptr(),
            out.len(),
            data.as_ptr().cast(),
            count,
            stride,
            2,
            0,
        )
    };
    if size == 0 {
        return Err(format!(
            "vertex codec: {count} elements of {stride} bytes did not fit"
        ));
    }
    out.truncate(size);
    Ok(out)
}

/// The step exponents (per axis: the grid is multiples of 2^e) of the extension's
/// `EXPONENTIAL` filter at `bits` mantissa bits (1..=24) with one exponent per axis (the
/// library's shared-component mode) for `positions`: 2^e is about max |x_c| / 2^(bits − 1).
pub fn exponential_grid(positions: &[[f32; 3]], bits: u32) -> [i32; 3] {
    let bits = bits.clamp(1, 24) as i32;
    let coded =
        meshopt::encode_filter_exp(positions, bits, meshopt::EncodeExpMode::SharedComponent);
    // the stored word is mantissa (low 24 bits) | step exponent (high 8 bits, signed)
    coded
        .first()
        .map_or([0; 3], |v| v.map(|w| (w >> 24) as u8 as i8 as i32))
}

/// The grid ([`exponential_grid`]) with the fewest mantissa bits whose step is at most
/// 2^-`bits` of `diag` on every axis (values far from the origin need more bits than values
/// around it), or the finest (24 bits, f32's own precision) when none is.
pub fn exponential_grid_within(positions: &[[f32; 3]], diag: f32, bits: u32) -> [i32; 3] {
    let step = diag as f64 * 2f64.powi(-(bits as i32));
    let big = positions.iter().flatten().fold(0f32, |m, x| m.max(x.abs()));
    if !(step > 0.0 && big > 0.0 && step.is_finite() && big.is_finite()) {
        return exponential_grid(positions, 24);
    }
    // the filter's step is about 2^(ceil(log2 big) − (m − 1)): start a bit below, step up
    let guess = (big as f64 / step).log2().floor() as i32;
    let within = |e: &[i32; 3]| e.iter().all(|&x| 2f64.powi(x) <= step);
    for m in guess.clamp(1, 24)..=24 {
        let e = exponential_grid(positions, m as u32);
        if within(&e) {
            return e;
        }
    }
    exponential_grid(positions, 24)
}

/// `p` rounded (half away from zero, as the filter's encoder rounds) to the grid of step
/// exponents `e` ([`exponential_grid`]): values on it are coded by the filter exactly.
pub fn snap_to_grid(p: [f32; 3], e: [i32; 3]) -> [f32; 3] {
    std::array::from_fn(|c| {
        let step = 2f64.powi(e[c]);
        let m = (p[c] as f64 / step).round();
        // beyond 2^24 steps the f32 is coarser than the grid already
        if m.abs() < 16_777_216.0 {
            // + 0.0: a value rounded to zero is +0, as the filter decodes it (not -0)
            (m * step) as f32 + 0.0
        } else {
            p[c]
        }
    })
}

/// `positions` on their own exponential-filter grid at `bits` mantissa bits
/// ([`exponential_grid`], [`snap_to_grid`]).
pub fn snap_to_exponential_grid(positions: &[[f32; 3]], bits: u32) -> Vec<[f32; 3]> {
    let e = exponential_grid(positions, bits);
    positions.iter().map(|&p| snap_to_grid(p, e)).collect()
}

/// The `EXPONENTIAL` filter's input (12-byte f32 VEC3 elements) for `data` at the fewest
/// mantissa bits that decode to exactly `data`, or `None` when no bit count does (data that
/// was not snapped with [`snap_to_exponential_grid`]). A grid is a refinement of every coarser
/// one, so exactness only grows with the bits and a bisection finds the fewest.
pub fn exponential_filter_exact(data: &[u8]) -> Option<Vec<u8>> {
    if data.is_empty() || !data.len().is_multiple_of(12) {
        return None;
    }
    let v: Vec<[f32; 3]> = words3(data)
        .into_iter()
        .map(|w| w.map(f32::from_bits))
        .collect();
    let exact = |bits: i32| {
        let coded = meshopt::encode_filter_exp(&v, bits, meshopt::EncodeExpMode::SharedComponent);
        let mut back = coded.clone();
        meshopt::decode_filter_exp(&mut back);
        let same = back
            .iter()
            .zip(&v)
            .all(|(b, x)| (0..3).all(|k| b[k] == x[k].to_bits()));
        same.then_some(coded)
    };
    // invariant: `best` is exact at `hi` bits, nothing at or below `lo` is
    let (mut lo, mut hi, mut best) = (0, 24, exact(24)?);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        match exact(mid) {
            Some(c) => (hi, best) = (mid, c),
            None => lo = mid,
        }
    }
    Some(
        best.iter()
            .flatten()
            .flat_map(|w| w.to_le_bytes())
            .collect(),
    )
}

/// Little-endian 32-bit words of `bytes`, three at a time (a trailing partial triple is
/// dropped).
fn words3(bytes: &[u8]) -> Vec<[u32; 3]> {
    bytes
        .chunks_exact(12)
        .map(|c| std::array::from_fn(|k| u32::from_le_bytes(std::array::from_fn(|b| c[4 * k + b]))))
        .collect()
}

/// A triangle list coded with the index codec (`TRIANGLES`). `vertex_count` bounds the
/// indices. The decoded list may rotate a triangle's corners (same winding, same triangle).
pub fn encode_triangles(indices: &[u32], vertex_count: usize) -> Result<Vec<u8>, String> {
    if !indices.len().is_multiple_of(3) {
        return Err(format!(
            "index codec: {} indices are not triangles",
            indices.len()
        ));
    }
    meshopt::encode_index_buffer(indices, vertex_count).map_err(|e| format!("index codec: {e}"))
}

/// `triangles` with each triangle's corners rotated (same winding, same order of triangles)
/// to an order the index codec (`TRIANGLES`) gives back as it is, so a triangle list whose
/// corners must not move (the SAC decoder's) can be coded with it. `None` when no such order
/// was found in a few rounds (then code the list with `INDICES`).
pub fn triangles_kept_by_codec(
    triangles: &[[u32; 3]],
    vertex_count: usize,
) -> Option<Vec<[u32; 3]>> {
    let mut tris = triangles.to_vec();
    for _ in 0..4 {
        let flat: Vec<u32> = tris.iter().flatten().copied().collect();
        let enc = encode_triangles(&flat, vertex_count).ok()?;
        let dec = decode_indices(&enc, flat.len(), 4, true).ok()?;
        let back = words3(&dec);
        if back == tris {
            return Some(tris);
        }
        tris = back;
    }
    None
}

/// An index sequence coded with the index sequence codec (`INDICES`), exactly as given.
pub fn encode_sequence(indices: &[u32], vertex_count: usize) -> Result<Vec<u8>, String> {
    meshopt::encode_index_sequence(indices, vertex_count).map_err(|e| format!("index codec: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vertex_round_trip_is_exact_at_every_stride() {
        for stride in [4usize, 8, 12, 16, 64] {
            let data: Vec<u8> = (0..stride * 37)
                .map(|i| ((i * 2654435761usize) >> 7) as u8 ^ (i / stride) as u8)
                .collect();
            let enc = encode_vertices(&data, stride).unwrap();
            // version 0, as EXT_meshopt_compression requires: header byte 0xa0
            assert_eq!(enc[0], 0xa0);
            assert_eq!(decode_vertices(&enc, 37, stride).unwrap(), data);
        }
        assert!(encode_vertices(&[0; 6], 6).is_err());
        assert!(decode_vertices(&[0xa0, 1, 2], 3, 12).is_err());
    }

    #[test]
    fn exponential_grid_is_exact_under_the_filter() {
        let pos: Vec<[f32; 3]> = (0..200)
            .map(|i| {
                let t = i as f32 * 0.1;
                [t.sin() * 3.0, t.cos() * 0.5 + 10.0, -t * 0.01]
            })
            .collect();
        for bits in [8u32, 14, 16, 24] {
            let snapped = snap_to_exponential_grid(&pos, bits);
            // the step on each axis: 2^(ceil(log2 max|x|) - (bits - 1))
            for k in 0..3 {
                let big = pos.iter().map(|p| p[k].abs()).fold(0f32, f32::max);
                let step = 2f32.powi(big.log2().ceil() as i32 - (bits as i32 - 1));
                for (a, b) in pos.iter().zip(&snapped) {
                    assert!(
                        (a[k] - b[k]).abs() <= step,
                        "bits {bits} axis {k}: {a:?} {b:?}"
                    );
                }
            }
            let bytes: Vec<u8> = snapped
                .iter()
                .flatten()
                .flat_map(|x| x.to_le_bytes())
                .collect();
            let mut filtered = exponential_filter_exact(&bytes).expect("snapped data is exact");
            Filter::Exponential.apply(&mut filtered, 12).unwrap();
            assert_eq!(filtered, bytes, "bits {bits}");
        }
        // full-precision values far apart in magnitude on one axis fit no shared exponent
        let wide: Vec<u8> = [[1000.0f32, 1.0, 1.0], [1.2345678e-3, 1.0, 1.0]]
            .iter()
            .flatten()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        assert!(exponential_filter_exact(&wide).is_none());
        assert!(exponential_filter_exact(&[0; 8]).is_none());
    }

    #[test]
    fn triangles_kept_by_codec_are_rotations_the_codec_gives_back() {
        // a 6 × 6 grid of quads, two triangles each
        let mut tris = Vec::new();
        for y in 0..6u32 {
            for x in 0..6u32 {
                let v = y * 7 + x;
                tris.push([v, v + 1, v + 7]);
                tris.push([v + 1, v + 8, v + 7]);
            }
        }
        let kept = triangles_kept_by_codec(&tris, 49).unwrap();
        for (a, b) in tris.iter().zip(&kept) {
            let rotations = [[a[0], a[1], a[2]], [a[1], a[2], a[0]], [a[2], a[0], a[1]]];
            assert!(rotations.contains(b), "{a:?} vs {b:?}");
        }
        let flat: Vec<u32> = kept.iter().flatten().copied().collect();
        let dec =
            decode_indices(&encode_triangles(&flat, 49).unwrap(), flat.len(), 4, true).unwrap();
        let want: Vec<u8> = flat.iter().flat_map(|i| i.to_le_bytes()).collect();
        assert_eq!(dec, want);
    }

    #[test]
    fn index_round_trips() {
        let tris: Vec<u32> = vec![0, 1, 2, 2, 1, 3, 3, 1, 4, 4, 5, 3];
        let enc = encode_triangles(&tris, 6).unwrap();
        assert_eq!(enc[0], 0xe1);
        let dec = decode_indices(&enc, tris.len(), 4, true).unwrap();
        let dec: Vec<u32> = dec
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        // the same triangles, each possibly rotated
        for (a, b) in tris.chunks_exact(3).zip(dec.chunks_exact(3)) {
            let rotations = [[a[0], a[1], a[2]], [a[1], a[2], a[0]], [a[2], a[0], a[1]]];
            assert!(rotations.contains(&[b[0], b[1], b[2]]), "{a:?} vs {b:?}");
        }
        let seq: Vec<u32> = vec![5, 0, 3, 3, 9, 1, 0];
        let enc = encode_sequence(&seq, 10).unwrap();
        let dec = decode_indices(&enc, seq.len(), 2, false).unwrap();
        let want: Vec<u8> = seq.iter().flat_map(|&i| (i as u16).to_le_bytes()).collect();
        assert_eq!(dec, want);
    }
}
