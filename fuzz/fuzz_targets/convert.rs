//! The converter's reader and baker on arbitrary bytes (GLB or glTF JSON): opening the document
//! (URI policy, whole-document checks, budgets), planning the conversion (baking every clip,
//! welding, what passes through). Any panic, hang or runaway allocation is a bug; errors are
//! the expected outcome for almost every input.
#![no_main]

use gltf_sac::bake::Document;
use gltf_sac::convert::{conversion_bake_options, plan};
use libfuzzer_sys::fuzz_target;

/// Vertex-frames one clip may bake here: the converter's own budget is meant for real assets
/// and would let a single input take seconds, too slow for a fuzzer's per-input budget.
const MAX_FUZZ_VERTEX_FRAMES: usize = 20_000;

fuzz_target!(|data: &[u8]| {
    // no folder: every external URI is refused, as the policy's tests check separately
    let Ok(doc) = Document::from_bytes(data, None) else {
        return;
    };
    let mut opts = conversion_bake_options(30.0);
    opts.max_vertex_frames = MAX_FUZZ_VERTEX_FRAMES;
    let _ = plan(&doc, &opts, false);
    let _ = plan(&doc, &opts, true);
});
