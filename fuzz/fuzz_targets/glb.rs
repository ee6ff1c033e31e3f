//! Fuzz target: a whole GLB file → GLB chunks → buffers → `EXT_spectral_animation` stream
//! descriptors → `Decoder::open` → a few frames of each stream. Covers the glTF JSON, buffer
//! view and accessor checks and the base-mesh reader besides the stream itself.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sac_decoder::gltf::{parse_glb, read_base_mesh, resolve_buffers_in, stream_descriptors};
use sac_decoder::stream::Decoder;
use sac_decoder_fuzz::MAX_FRAMES_PER_INPUT;

/// Streams opened per input (each open may derive a basis).
const MAX_STREAMS: usize = 2;
/// Base meshes larger than this are read but not decoded: an honest file of that size is
/// valid work, just too slow for a fuzzer's per-input budget.
const MAX_FUZZ_VERTICES: usize = 200;

fuzz_target!(|data: &[u8]| {
    let Ok((json, bin)) = parse_glb(data) else {
        return;
    };
    // External files are never loaded by the fuzzer.
    let Ok(buffers) = resolve_buffers_in(&json, bin, None) else {
        return;
    };
    let slices: Vec<&[u8]> = buffers.iter().map(|b| b.as_slice()).collect();
    let Ok(descs) = stream_descriptors(&json) else {
        return;
    };
    for (i, d) in descs.iter().enumerate().take(MAX_STREAMS) {
        match read_base_mesh(&json, &slices, d.mesh, d.primitive) {
            Ok((p, _)) if p.len() <= MAX_FUZZ_VERTICES => {}
            _ => continue,
        }
        let Ok(dec) = Decoder::open(&json, &slices, i) else {
            continue;
        };
        for frame in dec.take(MAX_FRAMES_PER_INPUT) {
            match frame {
                Ok(f) => assert!(f.iter().flatten().all(|x| x.is_finite())),
                Err(_) => break,
            }
        }
    }
});
