//! meshoptimizer's codecs as `EXT_meshopt_compression` uses them: the vertex codec at format
//! version 0 (the only one the extension allows; the library's default is 1), the index codecs
//! at version 1 (`TRIANGLES` and `INDICES`), and the decode-side filters.
//!
//! The vertex codec works on elements of any multiple of 4 bytes up to 256 (the bufferView's
//! stride), known only at run time, so it is called through the library's C interface; every
//! call checks the sizes it passes first.

use meshopt::ffi;

/// Largest element (byteStride) the vertex codec and the extension accept, bytes.
pub const MAX_STRIDE: usize = 256;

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

/// Decode `count` elements of `stride` bytes coded with the vertex codec (version 0 or 1).
pub fn decode_vertices(encoded: &[u8], count: usize, stride: usize) -> Result<Vec<u8>, String> {
    if stride == 0 || !stride.is_multiple_of(4) || stride > MAX_STRIDE {
        return Err(format!(
            "vertex codec: byteStride {stride} is not a multiple of 4 in [4, {MAX_STRIDE}]"
        ));
    }
    let len = count
        .checked_mul(stride)
        .ok_or_else(|| format!("vertex codec: {count} × {stride} bytes overflow"))?;
    let mut out = vec![0u8; len];
    // SAFETY: `out` holds `count × stride` bytes, the destination size the library writes;
    // `encoded` is read within its length (the decoder is safe on untrusted input).
    let rc = unsafe {
        ffi::meshopt_decodeVertexBuffer(
            out.as_mut_ptr().cast(),
            count,
            stride,
            encoded.as_ptr(),
            encoded.len(),
        )
    };
    if rc != 0 {
        return Err(format!("vertex codec: malformed data (error {rc})"));
    }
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

/// Decode `count` indices of `stride` bytes (2 or 4), little-endian bytes as glTF stores them.
pub fn decode_indices(
    encoded: &[u8],
    count: usize,
    stride: usize,
    triangles: bool,
) -> Result<Vec<u8>, String> {
    let fail = |e: meshopt::Error| format!("index codec: {e}");
    if triangles && !count.is_multiple_of(3) {
        return Err(format!(
            "index codec: TRIANGLES count {count} is not a multiple of 3"
        ));
    }
    match (stride, triangles) {
        (2, true) => meshopt::decode_index_buffer::<u16>(encoded, count)
            .map(|v| v.iter().flat_map(|i| i.to_le_bytes()).collect())
            .map_err(fail),
        (4, true) => meshopt::decode_index_buffer::<u32>(encoded, count)
            .map(|v| v.iter().flat_map(|i| i.to_le_bytes()).collect())
            .map_err(fail),
        (2, false) => meshopt::decode_index_sequence::<u16>(encoded, count)
            .map(|v| v.iter().flat_map(|i| i.to_le_bytes()).collect())
            .map_err(fail),
        (4, false) => meshopt::decode_index_sequence::<u32>(encoded, count)
            .map(|v| v.iter().flat_map(|i| i.to_le_bytes()).collect())
            .map_err(fail),
        _ => Err(format!("index codec: byteStride {stride} is not 2 or 4")),
    }
}

/// The extension's decode filters, applied in place after the vertex codec.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Filter {
    None,
    Octahedral,
    Quaternion,
    Exponential,
}

impl Filter {
    pub fn parse(name: &str) -> Option<Filter> {
        Some(match name {
            "NONE" => Filter::None,
            "OCTAHEDRAL" => Filter::Octahedral,
            "QUATERNION" => Filter::Quaternion,
            "EXPONENTIAL" => Filter::Exponential,
            _ => return None,
        })
    }

    /// Undo the filter on `data` (`count` elements of `stride` bytes, decoded by
    /// [`decode_vertices`]). The strides are the extension's: OCTAHEDRAL 4 or 8, QUATERNION 8,
    /// EXPONENTIAL a multiple of 4.
    pub fn apply(self, data: &mut [u8], stride: usize) -> Result<(), String> {
        let ok = match self {
            Filter::None => return Ok(()),
            Filter::Octahedral => stride == 4 || stride == 8,
            Filter::Quaternion => stride == 8,
            Filter::Exponential => stride.is_multiple_of(4) && stride > 0,
        };
        if !ok || !data.len().is_multiple_of(stride) {
            return Err(format!(
                "filter {self:?}: byteStride {stride} is not allowed"
            ));
        }
        let count = data.len() / stride;
        let p = data.as_mut_ptr().cast();
        // SAFETY: `data` holds `count × stride` bytes and the stride is one the filter takes.
        unsafe {
            match self {
                Filter::None => {}
                Filter::Octahedral => ffi::meshopt_decodeFilterOct(p, count, stride),
                Filter::Quaternion => ffi::meshopt_decodeFilterQuat(p, count, stride),
                Filter::Exponential => ffi::meshopt_decodeFilterExp(p, count, stride),
            }
        }
        Ok(())
    }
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
