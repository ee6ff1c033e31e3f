//! Integration tests of the codec: encoder → stream bytes → decoder, on the project's own
//! samples and on small synthetic meshes.

use std::path::PathBuf;

use gltf_sac::encode::{encode, EncoderOptions, VertexConversion};
use gltf_sac::input::{self, Sequence};
use gltf_sac::metrics;
use sac_decoder::stream::{BasisMode, Decoder};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn twist() -> Sequence {
    let r = root().join("samples");
    input::load(
        Some(&r.join("twist.obj")),
        r.join("twist.pc2").to_str().unwrap(),
    )
    .expect("bundled sample loads")
}

fn decode(bytes: &[u8], seq: &Sequence) -> Vec<Vec<[f32; 3]>> {
    Decoder::from_parts(bytes, &seq.frames[0], &seq.triangles)
        .expect("stream opens")
        .decode_all()
        .expect("stream decodes")
}

fn max_rel_error(a: &[Vec<[f32; 3]>], b: &[Vec<[f32; 3]>]) -> f64 {
    let (max, _) = metrics::vertex_errors(a, b);
    max / metrics::bbox_diagonal(&a[0])
}

#[test]
fn encoder_restored_frames_equal_decoder_output_bit_for_bit() {
    let seq = twist();
    let enc = encode(
        &seq,
        &EncoderOptions {
            bases: 60,
            ..Default::default()
        },
        |_, _| {},
    )
    .unwrap();
    let dec = decode(&enc.bytes, &seq);
    assert_eq!(dec.len(), seq.frames.len());
    for (i, (a, b)) in enc.restored.iter().zip(&dec).enumerate() {
        for (p, q) in a.iter().zip(b) {
            assert_eq!(
                p.map(f32::to_bits),
                q.map(f32::to_bits),
                "frame {i} differs"
            );
        }
    }
}

#[test]
fn every_frequency_slope_round_trips_bit_for_bit_and_coarser_costs_fewer_bits() {
    let seq = twist();
    let mut sizes = Vec::new();
    for slope in [-8i8, 0, 1, 4, 8] {
        let enc = encode(
            &seq,
            &EncoderOptions {
                bases: 60,
                frequency_slope: slope,
                ..Default::default()
            },
            |_, _| {},
        )
        .unwrap();
        assert_eq!(enc.restored, decode(&enc.bytes, &seq), "slope {slope}");
        sizes.push(enc.bytes.len());
    }
    // coarser high frequencies, fewer bits (same group steps)
    assert!(sizes.windows(2).all(|w| w[0] > w[1]), "{sizes:?}");
    let e = encode(
        &seq,
        &EncoderOptions {
            frequency_slope: 9,
            ..Default::default()
        },
        |_, _| {},
    )
    .err()
    .expect("slope 9 is refused")
    .to_string();
    assert!(e.contains("frequency slope"), "{e}");
}

#[test]
fn many_bases_and_a_fine_step_round_trip_closely() {
    let seq = twist();
    let n = seq.frames[0].len();
    // the spectral layer alone: per-triangle gradients are smoothed through vertex functions,
    // so even the full basis leaves a small error on this coarse tube
    let opts = EncoderOptions {
        bases: n,
        rotation_step: 1e-5,
        stretch_step: 1e-5,
        max_error: None,
        ..Default::default()
    };
    let enc = encode(&seq, &opts, |_, _| {}).unwrap();
    let spectral = max_rel_error(&seq.frames, &decode(&enc.bytes, &seq));
    // with the residual layer asked for 5e-5 of the diagonal
    let opts = EncoderOptions {
        max_error: Some(5e-5),
        ..opts
    };
    let enc = encode(&seq, &opts, |_, _| {}).unwrap();
    let e = max_rel_error(&seq.frames, &decode(&enc.bytes, &seq));
    println!("twist, l = {} of {n}: spectral layer {spectral:.2e}, with residual layer {e:.2e} of the diagonal ({} corrections)", enc.bases, enc.corrected_vertices);
    assert!(spectral <= 1e-2, "spectral layer max error {spectral}");
    assert!(e <= 1e-4, "max error {e} of the diagonal");
}

#[test]
fn same_input_gives_the_same_bytes() {
    let seq = twist();
    let o = EncoderOptions {
        bases: 40,
        ..Default::default()
    };
    let a = encode(&seq, &o, |_, _| {}).unwrap().bytes;
    let b = encode(&seq, &o, |_, _| {}).unwrap().bytes;
    assert_eq!(a, b);
}

#[test]
fn every_vertex_conversion_and_basis_mode_decodes() {
    let seq = twist();
    for vc in [
        VertexConversion::Seed,
        VertexConversion::Average,
        VertexConversion::Lsq,
    ] {
        for basis in [BasisMode::Derived, BasisMode::Embedded] {
            let o = EncoderOptions {
                bases: 30,
                vertex_conversion: vc,
                basis,
                ..Default::default()
            };
            let enc = encode(&seq, &o, |_, _| {}).unwrap();
            let dec = decode(&enc.bytes, &seq);
            assert_eq!(
                dec.last().unwrap(),
                enc.restored.last().unwrap(),
                "{vc:?} {basis:?}"
            );
            let e = max_rel_error(&seq.frames, &dec);
            // the seed's conversion is the known-unstable one (DESIGN.md §3): bounded, not good
            let bound = if vc == VertexConversion::Seed {
                0.5
            } else {
                0.05
            };
            assert!(
                e.is_finite() && e < bound,
                "{vc:?} {basis:?}: max error {e}"
            );
        }
    }
}

/// A strip of quads bending over time, plus a second strip, plus one degenerate triangle.
fn strips(with_degenerate: bool) -> Sequence {
    let (nx, ny) = (12usize, 4usize);
    let mut tris = Vec::new();
    let mut base = Vec::new();
    for s in 0..2 {
        let off = base.len() as u32;
        for y in 0..=ny {
            for x in 0..=nx {
                base.push([
                    x as f32 / nx as f32,
                    y as f32 / ny as f32 * 0.3,
                    s as f32 * 2.0,
                ]);
            }
        }
        let id = |x: usize, y: usize| off + (y * (nx + 1) + x) as u32;
        for y in 0..ny {
            for x in 0..nx {
                tris.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
                tris.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
            }
        }
    }
    if with_degenerate {
        // a zero-area sliver on the border of the first strip: three collinear vertices
        let a = base.len() as u32;
        base.push([1.0 + 1.0 / nx as f32, 0.0, 0.0]);
        tris.push([nx as u32, a, (ny * (nx + 1) + nx) as u32]);
        base[a as usize] = [1.0, 0.15, 0.0];
    }
    let frames = (0..12)
        .map(|f| {
            let t = f as f32 / 11.0;
            base.iter()
                .map(|p| {
                    let a = 0.8 * t * p[0];
                    [p[0] * a.cos(), p[1], p[2] + p[0] * a.sin()]
                })
                .collect()
        })
        .collect();
    Sequence {
        name: "strips".into(),
        triangles: tris,
        frames,
        fps: Some(24.0),
    }
}

#[test]
fn several_components_reconstruct_each_in_place() {
    let seq = strips(false);
    let enc = encode(
        &seq,
        &EncoderOptions {
            bases: 40,
            ..Default::default()
        },
        |_, _| {},
    )
    .unwrap();
    let dec = decode(&enc.bytes, &seq);
    let e = max_rel_error(&seq.frames, &dec);
    println!("two strips: max error {e:.2e}");
    assert!(e < 0.01, "max error {e}");
}

#[test]
fn coarser_side_information_costs_fewer_bits_and_round_trips() {
    let seq = strips(false);
    let mut sizes = Vec::new();
    for c in 0..=3u8 {
        let enc = encode(
            &seq,
            &EncoderOptions {
                bases: 40,
                rotation_step: 3.2e-2,
                stretch_step: 3.2e-2,
                side_coarseness: c,
                // the strips move alike: with references their side bits bottom out early
                rigid_references: false,
                ..Default::default()
            },
            |_, _| {},
        )
        .unwrap();
        assert_eq!(enc.restored, decode(&enc.bytes, &seq), "coarseness {c}");
        let e = max_rel_error(&seq.frames, &enc.restored);
        assert!(e < 0.05, "coarseness {c}: max error {e}");
        sizes.push(enc.stats.side_bits);
    }
    // the caps bind at this step (a quarter of it is 8e-3, above 2⁻¹⁰ rad and 2⁻¹² of the
    // diagonal), so each step of the coarseness (caps × 4) leaves the side information smaller
    assert!(sizes.windows(2).all(|w| w[0] > w[1]), "{sizes:?}");
    let e = encode(
        &seq,
        &EncoderOptions {
            side_coarseness: 4,
            ..Default::default()
        },
        |_, _| {},
    )
    .err()
    .expect("coarseness 4 is refused")
    .to_string();
    assert!(e.contains("coarseness"), "{e}");
}

#[test]
fn rigid_references_code_parts_that_move_together_in_fewer_bits_losslessly() {
    // the two strips bend alike: the second's rigid residuals equal the first's
    let seq = strips(false);
    let run = |seq: &Sequence, rigid_references: bool| {
        encode(
            seq,
            &EncoderOptions {
                bases: 40,
                rigid_references,
                ..Default::default()
            },
            |_, _| {},
        )
        .unwrap()
    };
    let (with, without) = (run(&seq, true), run(&seq, false));
    let refs = |bytes: &[u8]| {
        let mut r = sac_decoder::bitstream::Reader::new(bytes);
        sac_decoder::stream::StreamHeader::read(&mut r)
            .unwrap()
            .rigid_references
    };
    assert_eq!(refs(&with.bytes), vec![[0, 0], [1, 1]]);
    assert!(refs(&without.bytes).is_empty());
    // lossless: the same frames, decoded from both
    assert_eq!(with.restored, without.restored);
    assert_eq!(with.restored, decode(&with.bytes, &seq));
    assert_eq!(without.restored, decode(&without.bytes, &seq));
    println!(
        "two strips: side bits {} with references, {} without",
        with.stats.side_bits, without.stats.side_bits
    );
    assert!(with.stats.side_bits < without.stats.side_bits);
    // one component: nothing to refer to, the same bytes either way
    let one = twist();
    assert_eq!(run(&one, true).bytes, run(&one, false).bytes);
}

#[test]
fn a_degenerate_triangle_gives_finite_output() {
    let seq = strips(true);
    let enc = encode(
        &seq,
        &EncoderOptions {
            bases: 40,
            ..Default::default()
        },
        |_, _| {},
    )
    .unwrap();
    let dec = decode(&enc.bytes, &seq);
    assert!(dec
        .iter()
        .flatten()
        .all(|p| p.iter().all(|x| x.is_finite())));
    let e = max_rel_error(&seq.frames, &dec);
    assert!(e < 0.02, "max error {e}");
}

#[test]
fn a_truncated_or_altered_stream_is_a_clean_error() {
    let seq = twist();
    let enc = encode(
        &seq,
        &EncoderOptions {
            bases: 30,
            ..Default::default()
        },
        |_, _| {},
    )
    .unwrap();
    for cut in [0, 3, 10, 40, enc.bytes.len() / 2, enc.bytes.len() - 1] {
        let r = Decoder::from_parts(&enc.bytes[..cut], &seq.frames[0], &seq.triangles)
            .and_then(|mut d| d.decode_all());
        assert!(r.is_err(), "cut at {cut} decoded");
    }
    // a different base mesh: the derived basis fingerprint no longer matches
    let mut other = seq.frames[0].clone();
    other
        .iter_mut()
        .enumerate()
        .for_each(|(i, p)| p[0] += 0.05 * (i as f32 * 0.37).sin());
    let r = Decoder::from_parts(&enc.bytes, &other, &seq.triangles);
    assert!(
        matches!(r, Err(sac_decoder::DecodeError::BasisMismatch { .. })),
        "{:?}",
        r.err()
    );
}

#[test]
fn mutated_streams_never_panic() {
    let seq = twist();
    let enc = encode(
        &seq,
        &EncoderOptions {
            bases: 20,
            ..Default::default()
        },
        |_, _| {},
    )
    .unwrap();
    // a fixed xorshift sequence: byte flips at random places, deterministic across runs
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let (mut opened, mut failed) = (0, 0);
    for _ in 0..300 {
        let mut b = enc.bytes.clone();
        for _ in 0..1 + next() % 4 {
            let i = (next() % b.len() as u64) as usize;
            b[i] ^= 1 << (next() % 8);
        }
        match Decoder::from_parts(&b, &seq.frames[0], &seq.triangles) {
            Ok(mut d) => {
                opened += 1;
                if let Ok(frames) = d.decode_all() {
                    assert!(frames
                        .iter()
                        .flatten()
                        .all(|p| p.iter().all(|x| x.is_finite())));
                }
            }
            Err(_) => failed += 1,
        }
    }
    println!("300 mutated streams: {opened} opened, {failed} rejected at open");
}

#[test]
fn seeking_to_a_refresh_frame_gives_the_same_frames() {
    let seq = twist();
    let enc = encode(
        &seq,
        &EncoderOptions {
            bases: 30,
            refresh_interval: 10,
            ..Default::default()
        },
        |_, _| {},
    )
    .unwrap();
    let all = decode(&enc.bytes, &seq);
    let mut d = Decoder::from_parts(&enc.bytes, &seq.frames[0], &seq.triangles).unwrap();
    assert_eq!(d.seek_points(), vec![0, 1, 10, 20, 30, 40]);
    for target in [30, 10, 0, 40, 1] {
        d.seek(target).unwrap();
        let f = d.next_frame().unwrap().unwrap();
        assert_eq!(f, all[target], "frame {target}");
        if target + 1 < all.len() {
            assert_eq!(
                d.next_frame().unwrap().unwrap(),
                all[target + 1],
                "frame after {target}"
            );
        }
    }
    assert!(d.seek(15).is_err());
}

#[test]
fn trajectory_residual_layer_round_trips_and_lowers_the_error() {
    let seq = twist();
    let plain = EncoderOptions {
        bases: 30,
        rotation_step: 8e-3,
        stretch_step: 8e-3,
        max_error: None,
        refresh_interval: 8,
        ..Default::default()
    };
    let with = EncoderOptions {
        trajectory_components: 6,
        ..plain.clone()
    };
    let a = encode(&seq, &plain, |_, _| {}).unwrap();
    let b = encode(&seq, &with, |_, _| {}).unwrap();
    // the spectral part is untouched: same bytes up to the flags, then the layer
    assert_eq!(a.bytes[8..], b.bytes[8..a.bytes.len()]);
    assert_eq!(b.stats.stream_bits, b.bytes.len() as u64 * 8);
    assert_eq!(
        b.stats.trajectory_bits,
        (b.bytes.len() - a.bytes.len()) as u64 * 8
    );
    let dec = decode(&b.bytes, &seq);
    assert_eq!(dec, b.restored, "decoder output differs from the encoder's");
    // twist's residual is smooth over the surface: the layer's coefficients are coded
    // against their mesh neighbours' (flags bit 4), and the decoder undoes it exactly
    let flags = u16::from_le_bytes([b.bytes[6], b.bytes[7]]);
    assert_eq!(flags & 0x12, 0x12, "flags {flags:#x}");
    // with 12 components the layer is large enough for bit 5 (basis as temporal differences,
    // activity contexts) to pay for its tables; still the decoder's frames exactly
    let c = encode(
        &seq,
        &EncoderOptions {
            trajectory_components: 12,
            ..with.clone()
        },
        |_, _| {},
    )
    .unwrap();
    let flags12 = u16::from_le_bytes([c.bytes[6], c.bytes[7]]);
    assert_eq!(flags12 & 0x32, 0x32, "flags {flags12:#x}");
    assert_eq!(
        decode(&c.bytes, &seq),
        c.restored,
        "bit 5: decoder output differs"
    );
    let ka = metrics::kg_error(&seq.frames, &a.restored);
    let kb = metrics::kg_error(&seq.frames, &b.restored);
    println!(
        "twist: KG {ka:.3} % → {kb:.3} % with the layer ({} bytes)",
        b.bytes.len() - a.bytes.len()
    );
    assert!(kb < 0.8 * ka, "KG {ka} → {kb}");
    // seeking to a refresh frame gives the same frames as decoding straight through
    let mut d = Decoder::from_parts(&b.bytes, &seq.frames[0], &seq.triangles).unwrap();
    let seek = *d.seek_points().last().unwrap();
    assert!(seek >= 8);
    d.seek(seek).unwrap();
    for (i, f) in dec.iter().enumerate().skip(seek) {
        assert_eq!(
            &d.next_frame().unwrap().unwrap(),
            f,
            "frame {i} after seeking"
        );
    }
}
