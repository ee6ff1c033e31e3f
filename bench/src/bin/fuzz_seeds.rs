//! Writes the seed corpus of the cargo-fuzz targets (fuzz/corpus/{stream,glb}), committed in
//! the repository. Streams are real encoder output for the fixed grid mesh of
//! fuzz/src/lib.rs (included below, so seeds and target agree); each is checked to decode
//! before it is written.
//!
//!     cargo run --release -p sac-bench --bin fuzz_seeds            (writes into fuzz/corpus)

#[path = "../../../fuzz/src/lib.rs"]
#[allow(dead_code)]
mod fixture;

use gltf_sac::container::{to_glb_bytes, StreamRecord};
use gltf_sac::encode::pca::write_parts_coded;
use gltf_sac::encode::{encode, EncoderOptions};
use gltf_sac::input::Sequence;
use sac_decoder::bitstream::{Reader, Writer};
use sac_decoder::gltf::{parse_glb, resolve_buffers};
use sac_decoder::stream::{BasisMode, Decoder, StreamHeader};
use sac_decoder::trajectory::{temporal_differences, LowerNeighbours, PcaParts};

/// `frames` frames of the grid bending and twisting about its x axis, with a wave on top.
fn sequence(frames: usize, wave: f32) -> Sequence {
    let (base, triangles) = fixture::base_mesh();
    let frames = (0..frames)
        .map(|f| {
            let t = f as f32 / 8.0;
            base.iter()
                .map(|p| {
                    let a = 0.6 * t * p[0];
                    let (s, c) = a.sin_cos();
                    // frame 0 (t = 0) is exactly the fixture mesh
                    let z = p[2] + wave * t * (3.0 * p[0] + t).sin() * p[1];
                    [p[0], c * p[1] - s * z, s * p[1] + c * z]
                })
                .collect()
        })
        .collect();
    Sequence {
        name: "grid".into(),
        triangles,
        frames,
        fps: Some(24.0),
    }
}

/// A header edit applied to a variant's stream after encoding.
type Edit = fn(&mut StreamHeader);

/// The seeds: (name, frames, wave, options, header edit).
fn variants() -> Vec<(&'static str, usize, f32, EncoderOptions, Option<Edit>)> {
    let trajectory = EncoderOptions {
        bases: 6,
        max_error: None,
        refresh_interval: 3,
        trajectory_components: 3,
        ..Default::default()
    };
    // (name, frames, wave, options)
    let variants: Vec<(&str, usize, f32, EncoderOptions)> = vec![
        (
            "derived",
            9,
            0.1,
            EncoderOptions {
                bases: 10,
                refresh_interval: 4,
                ..Default::default()
            },
        ),
        // An embedded basis (flags bit 0) and a frequency slope (flags bit 2, an i8 in the
        // header).
        (
            "embedded",
            9,
            0.1,
            EncoderOptions {
                bases: 8,
                basis: BasisMode::Embedded,
                refresh_interval: 3,
                frequency_slope: 2,
                ..Default::default()
            },
        ),
        // Tight residual bound: frames carry vertex corrections.
        (
            "corrections",
            6,
            0.3,
            EncoderOptions {
                bases: 4,
                max_error: Some(0.001),
                refresh_interval: 0,
                ..Default::default()
            },
        ),
        // Coarse steps and no rotation removal: different tables and escapes.
        (
            "coarse",
            5,
            0.5,
            EncoderOptions {
                bases: 6,
                rotation_step: 0.05,
                stretch_step: 0.05,
                remove_rotation: false,
                max_error: None,
                ..Default::default()
            },
        ),
        // A trajectory residual layer after the segments (flags bit 1).
        ("trajectory", 7, 0.3, trajectory.clone()),
    ];
    let mut variants: Vec<(&str, usize, f32, EncoderOptions, Option<Edit>)> = variants
        .into_iter()
        .map(|(n, f, w, o)| (n, f, w, o, None))
        .collect();
    // The trajectory clip with the header's other optional parts: a rigid reference list
    // (flags bit 3; the grid is one component, so its one entry is "none") and the layer
    // coded with its neighbour prediction and activity contexts (flags bits 4 and 5; the
    // encoder leaves them off on so small a layer, so the layer is re-coded below: the same
    // frames, in the other coding).
    variants.push((
        "flags",
        7,
        0.3,
        trajectory,
        Some(|h| {
            h.rigid_references = vec![[0, 0]];
            h.trajectory_predicted = true;
            h.trajectory_contexts = true;
        }),
    ));
    variants
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = sac_bench::workspace_root().join("fuzz/corpus");
    let (base, tris) = fixture::base_mesh();
    std::fs::create_dir_all(root.join("stream"))?;
    std::fs::create_dir_all(root.join("glb"))?;
    for (name, frames, wave, opts, edit) in variants() {
        let seq = sequence(frames, wave);
        let mut enc = encode(&seq, &opts, |_, _| {})?;
        let plain_frames = Decoder::from_parts(&enc.bytes, &base, &tris)?.decode_all()?;
        if let Some(edit) = edit {
            let mut r = Reader::new(&enc.bytes);
            let mut h = StreamHeader::read(&mut r)?;
            let mut rest = enc.bytes[r.position()..].to_vec();
            edit(&mut h);
            if h.trajectory_contexts {
                let len = (enc.stats.trajectory_bits / 8 - 4) as usize;
                let mut parts = PcaParts::read(&rest[rest.len() - len..])?;
                let nb = LowerNeighbours::new(base.len(), &tris);
                nb.apply(&mut parts.coefficients, parts.k, false);
                temporal_differences(&mut parts.basis, frames - 1, false);
                let (layer, _) = write_parts_coded(&parts, Some(&nb));
                rest.truncate(rest.len() - len - 4);
                rest.extend_from_slice(&(layer.len() as u32).to_le_bytes());
                rest.extend_from_slice(&layer);
            }
            let mut w = Writer::default();
            h.write(&mut w);
            w.bytes(&rest);
            enc.bytes = w.bytes;
            if h.trajectory_contexts {
                // re-coded losslessly: the same frames
                let frames = Decoder::from_parts(&enc.bytes, &base, &tris)?.decode_all()?;
                assert_eq!(frames, plain_frames, "{name}: the re-coded layer differs");
            }
        }
        // The seed must decode, or the fixture and this generator disagree.
        let n = Decoder::from_parts(&enc.bytes, &base, &tris)?
            .decode_all()?
            .len();
        assert_eq!(n, frames);
        std::fs::write(root.join("stream").join(format!("{name}.sac")), &enc.bytes)?;
        let record = StreamRecord {
            name: name.into(),
            bytes: enc.bytes.clone(),
            frame_count: frames,
            frame_rate: 24.0,
            vertex_count: base.len(),
            basis: opts.basis,
            extras: None,
        };
        let glb = to_glb_bytes(&base, &tris, &[record])?;
        let (json, bin) = parse_glb(&glb)?;
        let bufs = resolve_buffers(&json, bin, |_, _| unreachable!("no external buffers"))?;
        let slices: Vec<&[u8]> = bufs.iter().map(|b| b.as_slice()).collect();
        assert_eq!(
            Decoder::open(&json, &slices, 0)?.decode_all()?.len(),
            frames
        );
        std::fs::write(root.join("glb").join(format!("{name}.glb")), &glb)?;
        println!(
            "{name}: stream {} bytes, GLB {} bytes",
            enc.bytes.len(),
            glb.len()
        );
    }
    Ok(())
}
