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
