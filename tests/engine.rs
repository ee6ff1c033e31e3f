//! The decoder's engine API (sac_decoder::engine) on real encoder output: clip listing,
//! streaming into caller buffers, normals, random access, whole-clip decode, and hostile bytes.

use gltf_sac::container::{to_glb_bytes, BasisMode, StreamRecord};
use sac_decoder::engine::Asset;
use sac_decoder::gltf::parse_glb;
use sac_decoder::normals::vertex_normals;
use sac_decoder::stream::Decoder;
use sac_decoder::DecodeError;
use std::path::PathBuf;

/// The wave sample encoded at a small l (fast), as a GLB.
fn wave_glb(basis: BasisMode) -> Vec<u8> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("samples");
    let seq = gltf_sac::input::load(
        Some(&root.join("wave.obj")),
        root.join("wave.mdd").to_str().unwrap(),
    )
    .unwrap();
    let opts = gltf_sac::encode::EncoderOptions {
        bases: 30,
        basis,
        ..Default::default()
    };
    let enc = gltf_sac::encode::encode(&seq, &opts, |_, _| {}).unwrap();
    let rec = StreamRecord {
        name: "wave clip".into(),
        bytes: enc.bytes,
        frame_count: seq.frames.len(),
        frame_rate: 24.0,
        vertex_count: seq.frames[0].len(),
        basis,
        extras: None,
    };
    to_glb_bytes(&seq.frames[0], &seq.triangles, &[rec]).unwrap()
}

fn reference_frames(glb: &[u8]) -> Vec<Vec<[f32; 3]>> {
    let (json, bin) = parse_glb(glb).unwrap();
    let buffers = [bin.unwrap()];
    Decoder::open(&json, &buffers, 0)
        .unwrap()
        .decode_all()
        .unwrap()
}

fn flat(p: &[[f32; 3]]) -> Vec<f32> {
    p.iter().flatten().copied().collect()
}

#[test]
fn plays_what_the_stream_decoder_gives() {
    for basis in [BasisMode::Derived, BasisMode::Embedded] {
        let glb = wave_glb(basis);
        let want = reference_frames(&glb);
        let asset = Asset::from_glb(&glb).unwrap();
        let clips = asset.clips();
        assert_eq!(clips.len(), 1);
        let c = &clips[0];
        assert_eq!(c.name, "wave clip");
        assert_eq!((c.mesh, c.primitive), (0, 0));
        assert_eq!(c.frame_count, want.len());
        assert_eq!(c.vertex_count, want[0].len());
        assert_eq!(c.basis.as_str(), basis.as_str());
        assert!((c.duration() - (want.len() - 1) as f32 / 24.0).abs() < 1e-6);
        // A point cache plays from frame 0; frame_at is STEP timing, clamped to the clip.
        assert_eq!((c.first_frame, c.codec_vertex_count), (0, c.vertex_count));
        assert_eq!(c.frame_at(0.0), 0);
        assert_eq!(c.frame_at(5.5 / 24.0), 5);
        assert_eq!(c.frame_at(-3.0), 0);
        assert_eq!(c.frame_at(f32::NAN), 0);
        assert_eq!(c.frame_at(1e9), want.len() - 1);

        let mut player = asset.player(0).unwrap();
        let n = 3 * player.vertex_count();
        let (mut pos, mut nrm) = (vec![0f32; n], vec![0f32; n]);
        let mut i = 0;
        while let Some(k) = player.next_frame_into(&mut pos, Some(&mut nrm)).unwrap() {
            assert_eq!(k, i);
            assert_eq!(pos, flat(&want[i]), "{basis:?} frame {i}");
            assert_eq!(nrm, flat(&vertex_normals(&want[i], player.triangles())));
            i += 1;
        }
        assert_eq!(i, want.len());
        // After the end: None, buffers untouched.
        pos.fill(7.0);
        assert_eq!(player.next_frame_into(&mut pos, None).unwrap(), None);
        assert!(pos.iter().all(|&x| x == 7.0));

        // Random access in an order that needs backward seeks and forward decoding.
        let last = want.len() - 1;
        for f in [last, 3, 0, 12, 11, 25, 1, last, 20] {
            player.frame_into(f, &mut pos, None).unwrap();
            assert_eq!(pos, flat(&want[f]), "frame_into({f})");
        }
        let all = player.decode_all().unwrap();
        assert_eq!(all, want.iter().flat_map(|f| flat(f)).collect::<Vec<_>>());
    }
}

#[test]
fn caller_mistakes_are_typed_errors() {
    let glb = wave_glb(BasisMode::Embedded);
    let asset = Asset::from_glb(&glb).unwrap();
    assert!(matches!(
        asset.player(1),
        Err(DecodeError::BadCount {
            what: "clip index",
            value: 1,
            limit: 1
        })
    ));
    let mut player = asset.player(0).unwrap();
    let n = 3 * player.vertex_count();
    let mut short = vec![0f32; n - 1];
    let mut ok = vec![0f32; n];
    assert!(matches!(
        player.next_frame_into(&mut short, None),
        Err(DecodeError::BadCount {
            what: "position buffer length",
            ..
        })
    ));
    assert!(matches!(
        player.next_frame_into(&mut ok, Some(&mut short)),
        Err(DecodeError::BadCount {
            what: "normal buffer length",
            ..
        })
    ));
    let frames = player.frame_count();
    assert!(matches!(
        player.frame_into(frames, &mut ok, None),
        Err(DecodeError::BadCount {
            what: "frame index",
            ..
        })
    ));
    assert!(matches!(
        player.normals_into(&mut ok),
        Err(DecodeError::BadValue {
            what: "normals",
            ..
        })
    ));
}

/// Truncations and byte flips anywhere in the file: every outcome is a value (Ok or a typed
/// error), never a panic, and the first frame never fails silently into NaN.
#[test]
fn hostile_bytes_never_panic() {
    let glb = wave_glb(BasisMode::Embedded);
    let play = |bytes: &[u8]| -> Result<(), DecodeError> {
        let asset = Asset::from_glb(bytes)?;
        for c in 0..asset.clips().len() {
            let mut p = asset.player(c)?;
            let mut pos = vec![0f32; 3 * p.vertex_count()];
            while p.next_frame_into(&mut pos, None)?.is_some() {
                assert!(pos.iter().all(|x| x.is_finite()), "non-finite output");
            }
        }
        Ok(())
    };
    play(&glb).unwrap();
    let mut errors = 0;
    let step = (glb.len() / 150).max(1);
    for cut in (0..glb.len()).step_by(step) {
        errors += play(&glb[..cut]).is_err() as usize;
        let mut flipped = glb.clone();
        flipped[cut] ^= 0x5A;
        let _ = play(&flipped);
    }
    // Every truncation breaks the GLB length check, so each must be an error.
    assert_eq!(errors, (0..glb.len()).step_by(step).count());
}
