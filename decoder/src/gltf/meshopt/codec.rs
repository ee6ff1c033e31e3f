//! The decode side of meshoptimizer's codecs as `EXT_meshopt_compression` uses them: the vertex
//! codec (versions 0 and 1), the index codecs (`TRIANGLES`, `INDICES`) and the filters.
//!
//! The vertex codec's element size (the view's byteStride) is known only at run time, so it is
//! called through the library's C interface; every call checks the sizes it passes first. The
//! library's decoders are written for untrusted input (malformed data gives an error code).
#![allow(unsafe_code)]

use meshopt::ffi;

/// Largest element (byteStride) the vertex codec and the extension accept, bytes.
pub const MAX_STRIDE: usize = 256;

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
