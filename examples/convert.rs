//! The library calls behind `gltf-sac IN OUT`, without the command line's options:
//!
//!     cargo run --release --example convert -- samples/skinned_tube.glb out/skinned_tube.glb
//!     cargo run --release --example convert -- samples/twist.pc2 out/twist.glb samples/twist.obj
//!
//! A glTF input (.glb / .gltf) is baked and every deforming primitive coded into the
//! `EXT_spectral_animation` extension ([`convert::convert`]); a point cache (.pc2 / .mdd, with
//! the OBJ that gives its triangles) is coded as one stream ([`encode::encode`]) and written as
//! a new glTF ([`container::write_sac`]). Both use the default settings. Prints the sizes.

use gltf_sac::bake::Document;
use gltf_sac::container::{self, StreamRecord};
use gltf_sac::convert::{self, ConvertOptions};
use gltf_sac::encode::{self, EncoderOptions};
use gltf_sac::input;
use std::error::Error;
use std::path::Path;

/// Frames per second of a point cache that does not state its own.
const DEFAULT_FPS: f32 = 30.0;

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (src, dst, mesh) = match args.as_slice() {
        [s, d] => (Path::new(s), Path::new(d), None),
        [s, d, m] => (Path::new(s), Path::new(d), Some(Path::new(m))),
        _ => return Err("usage: convert IN.glb OUT.glb | convert IN.pc2 OUT.glb MESH.obj".into()),
    };
    if let Some(dir) = dst.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let ext = src.extension().and_then(|e| e.to_str()).unwrap_or("");
    let streams = if ext.eq_ignore_ascii_case("glb") || ext.eq_ignore_ascii_case("gltf") {
        convert_gltf(src, dst)?
    } else {
        convert_point_cache(src, mesh, dst)?
    };
    // a .gltf output keeps its buffer in the .bin beside it
    let bin = match container::OutputFormat::from_path(dst) {
        container::OutputFormat::GltfExternalBin => {
            std::fs::metadata(dst.with_extension("bin")).map_or(0, |m| m.len())
        }
        _ => 0,
    };
    let out_bytes = std::fs::metadata(dst)?.len() + bin;
    println!(
        "{}: {streams} stream(s), {} -> {out_bytes} bytes",
        dst.display(),
        std::fs::metadata(src)?.len(),
    );
    Ok(())
}

/// Bake the glTF's animations and code each deforming primitive; returns the stream count.
fn convert_gltf(src: &Path, dst: &Path) -> Result<usize, Box<dyn Error>> {
    let doc = Document::open(src)?;
    // the progress callback gets (stream, streams, frame, frames)
    let out = convert::convert(
        &doc,
        src.parent(),
        &ConvertOptions::default(),
        |_, _, _, _| {},
    )?;
    let format = container::OutputFormat::from_path(dst);
    container::write_document(dst, &out.json, &out.bin, format)?;
    for e in &out.encoded {
        println!(
            "  clip {:?} node {}: {} frames of {} vertices, {} stream bytes",
            e.clip, e.node, e.frames, e.gltf_vertices, e.bytes
        );
    }
    Ok(out.encoded.len())
}

/// Code a point cache over its mesh as one stream in a new glTF; returns the stream count (1).
fn convert_point_cache(
    src: &Path,
    mesh: Option<&Path>,
    dst: &Path,
) -> Result<usize, Box<dyn Error>> {
    let seq = input::load(mesh, &src.to_string_lossy())?;
    let opts = EncoderOptions::default();
    // the progress callback gets (frame, frames)
    let enc = encode::encode(&seq, &opts, |_, _| {})?;
    let record = StreamRecord {
        name: seq.name.clone(),
        bytes: enc.bytes.clone(),
        frame_count: seq.frames.len(),
        frame_rate: seq
            .fps
            .filter(|f| f.is_finite() && *f > 0.0)
            .unwrap_or(DEFAULT_FPS),
        vertex_count: seq.frames[0].len(),
        basis: opts.basis,
        extras: None,
    };
    container::write_sac(dst, &seq.frames[0], &seq.triangles, &[record])?;
    println!(
        "  {}: {} frames of {} vertices, {} stream bytes",
        seq.name,
        seq.frames.len(),
        seq.frames[0].len(),
        enc.bytes.len()
    );
    Ok(1)
}
