//! The Alembic reader on arbitrary bytes: the structural checks, `ogawa-rs`'s parse of the
//! checked archive, the object tree, Xform stacks, PolyMesh samples, triangulation and
//! splitting, and the glTF vertices and weld of every mesh. Any panic, hang or runaway
//! allocation is a bug; errors are the expected outcome for almost every input.
#![no_main]

use gltf_sac::input::alembic::parse_alembic;
use gltf_sac::input::Limits;
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    // a coordinate budget for a fuzzer's per-input time, not a real cache's
    let limits = Limits {
        max_coordinates: 1 << 20,
        ..Limits::default()
    };
    let Ok(scene) = parse_alembic(Path::new("fuzz.abc"), data, &limits) else {
        return;
    };
    for m in scene.nodes.iter().filter_map(|n| n.mesh.as_ref()) {
        let w = m.weld();
        let _ = w.codec_triangles(&m.triangles);
        for f in 0..m.frames.len() {
            let _ = m.gltf_frame(f);
        }
    }
});
