//! A corpus of hand-made hostile files, generated here from one real clip:
//! each kind of damage must give its own clean `DecodeError` — the variant and the object the
//! message names are asserted — never a panic, a NaN frame or silent garbage.
//!
//! The clip is real encoder output for the fixed grid mesh of the fuzz targets
//! (fuzz/src/lib.rs), damaged one field at a time: through `StreamHeader` for header fields,
//! by rebuilding segments for frame data, and through the glTF JSON for container damage.

#[path = "../fuzz/src/lib.rs"]
#[allow(dead_code)]
mod fixture;

use std::sync::OnceLock;

use gltf_sac::container::{encode_glb, to_glb_bytes, StreamRecord};
use gltf_sac::encode::{encode, EncoderOptions};
use gltf_sac::input::Sequence;
use sac_decoder::bitstream::{Reader, Writer};
use sac_decoder::gltf::{
    decode_data_uri, parse_glb, resolve_buffers, stream_descriptors, NormalSource,
};
use sac_decoder::stream::{BasisMode, Decoder, StreamHeader, MAX_BASIS_ENTRIES, MAX_FRAMES};
use sac_decoder::DecodeError;
use serde_json::{json, Value};

const FRAMES: usize = 7;

use fixture::Mesh;

fn mesh() -> &'static Mesh {
    static M: OnceLock<Mesh> = OnceLock::new();
    M.get_or_init(fixture::base_mesh)
}

/// A 7-frame clip of the grid bending (frame 0 = the fixture mesh), refresh every 3 frames,
/// so it has segments starting at frames 1, 3 and 6.
fn encode_clip(basis: BasisMode) -> Vec<u8> {
    encode_grid(EncoderOptions {
        bases: 8,
        basis,
        refresh_interval: 3,
        ..Default::default()
    })
}

/// The bending grid clip encoded with `opts`.
fn encode_grid(opts: EncoderOptions) -> Vec<u8> {
    let (base, triangles) = mesh().clone();
    let frames = (0..FRAMES)
        .map(|f| {
            let a = 0.1 * f as f32;
            base.iter()
                .map(|p| {
                    let (s, c) = (a * p[0]).sin_cos();
                    [p[0], c * p[1] - s * p[2], s * p[1] + c * p[2]]
                })
                .collect()
        })
        .collect();
    let seq = Sequence {
        name: "grid".into(),
        triangles,
        frames,
        fps: Some(24.0),
    };
    encode(&seq, &opts, |_, _| {})
        .expect("grid clip encodes")
        .bytes
}

fn clip(basis: BasisMode) -> &'static [u8] {
    static D: OnceLock<Vec<u8>> = OnceLock::new();
    static E: OnceLock<Vec<u8>> = OnceLock::new();
    match basis {
        BasisMode::Derived => D.get_or_init(|| encode_clip(basis)),
        BasisMode::Embedded => E.get_or_init(|| encode_clip(basis)),
    }
}

/// Open `bytes` against the fixture mesh; the error if it fails.
fn open_err(bytes: &[u8]) -> DecodeError {
    open_err_on(bytes, &mesh().0, &mesh().1)
}

fn open_err_on(bytes: &[u8], base: &[[f32; 3]], tris: &[[u32; 3]]) -> DecodeError {
    match Decoder::from_parts(bytes, base, tris) {
        Ok(_) => panic!("hostile stream was accepted"),
        Err(e) => e,
    }
}

/// Opens fine, then decoding fails at a frame: (frame, the error inside the Frame context).
fn frame_err(bytes: &[u8]) -> (usize, DecodeError) {
    let mut dec = Decoder::from_parts(bytes, &mesh().0, &mesh().1).expect("stream opens");
    match dec.decode_all() {
        Ok(_) => panic!("hostile frame data was accepted"),
        Err(DecodeError::Frame { frame, error }) => (frame, *error),
        Err(e) => panic!("frame error without its Frame context: {e:?}"),
    }
}

macro_rules! assert_kind {
    ($e:expr, $pat:pat) => {{
        let e = $e;
        assert!(matches!(e, $pat), "unexpected error: {e:?}");
        e
    }};
}

/// Assert the error's message contains `needle` (the object it names).
fn names(e: &DecodeError, needle: &str) {
    let m = e.to_string();
    assert!(m.contains(needle), "message {m:?} does not name {needle:?}");
}

/// The parsed header and where it ends.
fn header(bytes: &[u8]) -> (StreamHeader, usize) {
    let mut r = Reader::new(bytes);
    let h = StreamHeader::read(&mut r).expect("genuine header");
    (h, r.position())
}

/// The stream with its header replaced by `h` (segments unchanged).
fn with_header(bytes: &[u8], h: &StreamHeader) -> Vec<u8> {
    let (_, end) = header(bytes);
    let mut w = Writer::default();
    h.write(&mut w);
    w.bytes(&bytes[end..]);
    w.bytes
}

fn edit_header(basis: BasisMode, f: impl FnOnce(&mut StreamHeader)) -> Vec<u8> {
    let bytes = clip(basis);
    let (mut h, _) = header(bytes);
    f(&mut h);
    with_header(bytes, &h)
}

/// Header bytes and the segments of a stream.
fn segments(bytes: &[u8]) -> (Vec<u8>, Vec<Vec<u8>>) {
    let (_, end) = header(bytes);
    let mut r = Reader::new(&bytes[end..]);
    let n = r.u32("segment count").unwrap() as usize;
    let lens: Vec<usize> = (0..n)
        .map(|_| r.u32("segment length").unwrap() as usize)
        .collect();
    let segs = lens
        .iter()
        .map(|&l| r.take(l, "segment").unwrap().to_vec())
        .collect();
    assert_eq!(r.remaining(), 0);
    (bytes[..end].to_vec(), segs)
}

fn assemble(head: &[u8], segs: &[Vec<u8>]) -> Vec<u8> {
    let mut w = Writer::default();
    w.bytes(head);
    w.u32(segs.len() as u32);
    for s in segs {
        w.u32(s.len() as u32);
    }
    for s in segs {
        w.bytes(s);
    }
    w.bytes
}

/// The derived clip with segment 0 (frames 1–2) given `side` as its side data (the
/// corrections) and its original rigid data and coded coefficients.
fn with_side(side: &[u8]) -> Vec<u8> {
    with_side_in(clip(BasisMode::Derived), side)
}

fn with_side_in(bytes: &[u8], side: &[u8]) -> Vec<u8> {
    let (head, mut segs) = segments(bytes);
    let mut r = Reader::new(&segs[0]);
    let n = r.varint("side length").unwrap() as usize;
    let rest = segs[0][r.position() + n..].to_vec();
    let mut w = Writer::default();
    w.varint(side.len() as u32);
    w.bytes(side);
    w.bytes(&rest);
    segs[0] = w.bytes;
    assemble(&head, &segs)
}

/// Side data of one frame: `tail` writes its correction list (count, then the corrections).
fn side(tail: impl FnOnce(&mut Writer)) -> Vec<u8> {
    let mut w = Writer::default();
    tail(&mut w);
    w.bytes
}

#[test]
fn the_genuine_clips_decode() {
    // Without this the tests below could pass on a clip that never decoded at all.
    for basis in [BasisMode::Derived, BasisMode::Embedded] {
        let frames = Decoder::from_parts(clip(basis), &mesh().0, &mesh().1)
            .unwrap()
            .decode_all()
            .unwrap();
        assert_eq!(frames.len(), FRAMES);
        let (_, segs) = segments(clip(basis));
        assert_eq!(segs.len(), 3, "segments at frames 1, 3 and 6");
    }
}

#[test]
fn every_truncation_is_reported_as_missing_bytes() {
    for basis in [BasisMode::Derived, BasisMode::Embedded] {
        let bytes = clip(basis);
        let (_, header_end) = header(bytes);
        for n in 0..bytes.len() {
            let e = open_err(&bytes[..n]);
            if n < header_end {
                assert_kind!(e, DecodeError::Truncated { .. });
            } else {
                // Past the header the frame count may already be more than the rest can hold.
                assert!(
                    matches!(
                        e,
                        DecodeError::Truncated {
                            what: "segment count" | "segment length" | "segment",
                            ..
                        }
                    ) || matches!(e, DecodeError::BadCount { what, .. } if what.starts_with("frame count")),
                    "{basis} prefix {n}: {e:?}"
                );
            }
        }
        let e = open_err(&bytes[..3]);
        names(
            &assert_kind!(e, DecodeError::Truncated { what: "magic", .. }),
            "magic",
        );
        let e = open_err(&bytes[..5]);
        names(
            &assert_kind!(
                e,
                DecodeError::Truncated {
                    what: "version",
                    offset: 4
                }
            ),
            "version",
        );
    }
}

#[test]
fn wrong_magic_version_and_flags() {
    let mut b = clip(BasisMode::Derived).to_vec();
    b[0] = b'X';
    names(
        &assert_kind!(open_err(&b), DecodeError::BadMagic { what: "stream" }),
        "stream",
    );
    let mut b = clip(BasisMode::Derived).to_vec();
    // version 1 (varint rigid side information) is not read any more, nor any future one
    for v in [1u16, 3] {
        b[4..6].copy_from_slice(&v.to_le_bytes());
        names(
            &assert_kind!(open_err(&b), DecodeError::UnsupportedVersion(_)),
            &format!("version {v}"),
        );
    }
    let mut b = clip(BasisMode::Derived).to_vec();
    b[6..8].copy_from_slice(&0x40u16.to_le_bytes());
    names(
        &assert_kind!(open_err(&b), DecodeError::BadValue { what: "flags", .. }),
        "0x40",
    );
    // the trajectory prediction flag without a trajectory layer
    b[6..8].copy_from_slice(&0x10u16.to_le_bytes());
    names(
        &assert_kind!(open_err(&b), DecodeError::BadValue { what: "flags", .. }),
        "bit 4",
    );
    // the trajectory contexts flag without the prediction
    b[6..8].copy_from_slice(&0x22u16.to_le_bytes());
    names(
        &assert_kind!(open_err(&b), DecodeError::BadValue { what: "flags", .. }),
        "bit 5",
    );
    let mut b = clip(BasisMode::Derived).to_vec();
    b[23] = 8; // function count
    assert_kind!(
        open_err(&b),
        DecodeError::BadValue {
            what: "function count",
            ..
        }
    );
}

#[test]
fn counts_larger_than_the_bytes_or_the_limits() {
    let e = open_err(&edit_header(BasisMode::Derived, |h| h.frame_count = 0));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "frame count",
            value: 0,
            ..
        }
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.frame_count = MAX_FRAMES + 1
    }));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "frame count",
            ..
        }
    );
    // Within the limit, but 100 000 frames cannot fit in a few hundred bytes: rejected before
    // the segment table is sized by it.
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.frame_count = 100_000
    }));
    let e = assert_kind!(e, DecodeError::BadCount { value: 100_000, .. });
    names(&e, "more frames than the stream bytes can hold");
    let e = open_err(&edit_header(BasisMode::Derived, |h| h.basis_count = 21));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "basis count",
            value: 21,
            limit: 20
        }
    );
    // a derived basis costs no bytes, so its size has a cap of its own (memory, eigen-solve time)
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.vertex_count = 1 << 26
    }));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "basis entries (vertices × bases)",
            limit: MAX_BASIS_ENTRIES,
            ..
        }
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| h.band_starts.clear()));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "band count",
            value: 0,
            ..
        }
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| h.basis_request = 1));
    assert_kind!(
        e,
        DecodeError::BadValue {
            what: "basis request",
            ..
        }
    );
    // Header says 21 vertices / 23 triangles, the glTF primitive has 20 / 24.
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.vertex_count = 21;
        h.basis_count = 8;
    }));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "stream vertex count vs base mesh",
            value: 21,
            limit: 20
        }
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| h.triangle_count = 23));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "stream triangle count vs base mesh",
            ..
        }
    );
    // Segment table: a count that does not match the refresh interval, a length past the end.
    let bytes = clip(BasisMode::Derived);
    let (_, end) = header(bytes);
    let mut b = bytes.to_vec();
    b[end..end + 4].copy_from_slice(&7u32.to_le_bytes());
    assert_kind!(
        open_err(&b),
        DecodeError::BadCount {
            what: "segment count",
            value: 7,
            limit: 3
        }
    );
    let mut b = bytes.to_vec();
    b[end + 4..end + 8].copy_from_slice(&100_000u32.to_le_bytes());
    names(
        &assert_kind!(
            open_err(&b),
            DecodeError::Truncated {
                what: "segment",
                ..
            }
        ),
        "segment",
    );
}

#[test]
fn nan_inf_and_non_positive_steps() {
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.quant.steps[4] = f32::NAN
    }));
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "quantization step",
                ..
            }
        ),
        "NaN is not finite",
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.quant.rotation_step = f32::INFINITY
    }));
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "rotation step",
                ..
            }
        ),
        "inf is not finite",
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.quant.translation_step = -1.0
    }));
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "translation step",
                ..
            }
        ),
        "not positive",
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.quant.correction_step = 0.0
    }));
    assert_kind!(
        e,
        DecodeError::BadValue {
            what: "correction step",
            ..
        }
    );
}

#[test]
fn bad_bands_and_frequency_tables() {
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.band_starts = vec![0, 5, 5];
        h.tables = vec![vec![1]; 27];
    }));
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "band start",
                ..
            }
        ),
        "band 2 starts at 5",
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| h.band_starts[0] = 1));
    assert_kind!(
        e,
        DecodeError::BadValue {
            what: "band start",
            ..
        }
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.tables[3] = Vec::new()
    }));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "table alphabet size",
            value: 0,
            ..
        }
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.tables[3] = vec![1; 300]
    }));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "table alphabet size",
            value: 300,
            limit: 256
        }
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.tables[5] = vec![0, 0, 0]
    }));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "frequency table total",
            value: 0,
            ..
        }
    );
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.tables[0] = vec![4000, 97]
    }));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "frequency table total",
            value: 4097,
            limit: 4096
        }
    );
}

#[test]
fn a_basis_fingerprint_that_does_not_match() {
    // The mesh moved a little: the derived basis is not the encoder's.
    let (mut base, tris) = mesh().clone();
    base[7][2] += 0.05;
    let e = open_err_on(clip(BasisMode::Derived), &base, &tris);
    names(
        &assert_kind!(e, DecodeError::BasisMismatch { .. }),
        "re-encode with --basis embedded",
    );
    // The stored eigenvalue sum altered (SAF2: an f64 at bytes 16..24).
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.fingerprint[16 + 6] ^= 0x40
    }));
    names(
        &assert_kind!(e, DecodeError::BasisMismatch { .. }),
        "eigenvalue sum",
    );
    // The last probe projection off by 0.5 (the basis vector differs: a flipped sign or a
    // rotated cluster moves it by order 1; the tolerance is 1e-2; stored in 1/1024).
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        let n = h.fingerprint.len();
        let b = &mut h.fingerprint[n - 2..];
        let s = i16::from_le_bytes([b[0], b[1]]).wrapping_add(512);
        b.copy_from_slice(&s.to_le_bytes());
    }));
    names(&assert_kind!(e, DecodeError::BasisMismatch { .. }), "H_");
    // An unknown fingerprint magic.
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.fingerprint[3] = b'9'
    }));
    names(
        &assert_kind!(e, DecodeError::BasisMismatch { .. }),
        "neither SAF1 nor SAF2",
    );
    // A fingerprint of the wrong size is rejected before the eigen-solve.
    let e = open_err(&edit_header(BasisMode::Derived, |h| {
        h.fingerprint.truncate(20)
    }));
    names(
        &assert_kind!(e, DecodeError::BasisMismatch { .. }),
        "stored fingerprint has 20 bytes",
    );
}

#[test]
fn a_damaged_embedded_basis() {
    let edit = |f: &dyn Fn(&mut Vec<u8>)| {
        open_err(&edit_header(BasisMode::Embedded, |h| {
            f(h.embedded_basis.as_mut().unwrap())
        }))
    };
    let l = {
        let (h, _) = header(clip(BasisMode::Embedded));
        let b = h.embedded_basis.unwrap();
        u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize
    };
    let e = edit(&|b| b[0] = b'X');
    names(
        &assert_kind!(
            e,
            DecodeError::BadMagic {
                what: "embedded basis"
            }
        ),
        "embedded basis",
    );
    let e = edit(&|b| b[4..8].copy_from_slice(&19u32.to_le_bytes()));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "embedded basis vertex count",
            value: 19,
            limit: 20
        }
    );
    let e = edit(&|b| b[8..12].copy_from_slice(&21u32.to_le_bytes()));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "embedded basis size",
            value: 21,
            limit: 20
        }
    );
    let e = edit(&|b| {
        b.pop();
        b.pop();
    });
    assert_kind!(
        e,
        DecodeError::Truncated {
            what: "embedded basis vectors",
            ..
        }
    );
    let e = edit(&|b| b.extend_from_slice(&[0, 0]));
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "embedded basis length",
            ..
        }
    );
    let e = edit(&|b| b[12..16].copy_from_slice(&f32::NAN.to_le_bytes()));
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "embedded eigenvalue",
                ..
            }
        ),
        "λ_0 = NaN",
    );
    let at = 12 + 4 * l;
    let e = edit(&|b| b[at..at + 4].copy_from_slice(&f32::INFINITY.to_le_bytes()));
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "embedded basis scale",
                ..
            }
        ),
        "vector 0: inf",
    );
}

#[test]
fn a_bad_base_mesh() {
    let (mut base, tris) = mesh().clone();
    base[3][1] = f32::NAN;
    let e = open_err_on(clip(BasisMode::Derived), &base, &tris);
    names(&assert_kind!(e, DecodeError::BadMesh(_)), "non-finite");
    let (base, mut tris) = mesh().clone();
    tris[5][1] = 99;
    let e = open_err_on(clip(BasisMode::Derived), &base, &tris);
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "triangle index",
                ..
            }
        ),
        "triangle 5 uses vertex 99",
    );
}

#[test]
fn bad_frame_data_names_its_frame() {
    // More corrections than vertices.
    let (f, e) = frame_err(&with_side(&side(|w| w.varint(1000))));
    assert_eq!(f, 1);
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "corrections in frame",
            value: 1000,
            limit: 20
        }
    );
    // A correction of a vertex that does not exist.
    let (f, e) = frame_err(&with_side(&side(|w| {
        w.varint(1);
        w.varint(25);
        for _ in 0..3 {
            w.svarint(0);
        }
    })));
    assert_eq!(f, 1);
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "correction vertex",
                ..
            }
        ),
        "vertex 25",
    );
    // Side data that ends inside the frame, and before the segment's second frame.
    let (f, e) = frame_err(&with_side(&[]));
    assert_eq!(f, 1);
    assert_kind!(
        e,
        DecodeError::Truncated {
            what: "correction count",
            ..
        }
    );
    let (f, e) = frame_err(&with_side(&[0]));
    assert_eq!(f, 2);
    assert_kind!(
        e,
        DecodeError::Truncated {
            what: "correction count",
            ..
        }
    );
    // Rigid data that runs past the segment.
    let (head, mut segs) = segments(clip(BasisMode::Derived));
    let mut r = Reader::new(&segs[0]);
    let n = r.varint("side length").unwrap() as usize;
    let mut w = Writer::default();
    w.varint(n as u32);
    w.bytes(&segs[0][r.position()..r.position() + n]);
    w.varint(1 << 20);
    segs[0] = w.bytes;
    let (f, e) = frame_err(&assemble(&head, &segs));
    assert_eq!(f, 1);
    assert_kind!(
        e,
        DecodeError::Truncated {
            what: "segment rigid data",
            ..
        }
    );
    // A segment whose side length runs past its end.
    let (head, mut segs) = segments(clip(BasisMode::Derived));
    let mut w = Writer::default();
    w.varint(10_000);
    w.bytes(&[0; 16]);
    segs[1] = w.bytes;
    let (f, e) = frame_err(&assemble(&head, &segs));
    assert_eq!(f, 3, "segment 1 starts at frame 3");
    assert_kind!(
        e,
        DecodeError::Truncated {
            what: "segment side data",
            ..
        }
    );
    // Coded coefficients that are not whole 32-bit words.
    let (head, mut segs) = segments(clip(BasisMode::Derived));
    segs[2].push(0);
    let (f, e) = frame_err(&assemble(&head, &segs));
    assert_eq!(f, 6);
    assert_kind!(
        e,
        DecodeError::BadValue {
            what: "coded segment length",
            ..
        }
    );
}

#[test]
fn a_frame_beyond_the_f32_range_is_an_error_not_inf() {
    // Found by the `stream` fuzz target: finite in f64, ±Inf once cast to f32.
    let bytes = edit_header(BasisMode::Derived, |h| h.quant.correction_step = 1e30);
    let (f, e) = frame_err(&with_side_in(
        &bytes,
        &side(|w| {
            w.varint(1);
            w.varint(4);
            for _ in 0..3 {
                w.svarint(i32::MAX);
            }
        }),
    ));
    assert_eq!(f, 1);
    let e = assert_kind!(e, DecodeError::Numerical(_));
    names(&e, "vertex 4 is outside the f32 range");
    assert!(DecodeError::Frame {
        frame: 1,
        error: Box::new(e)
    }
    .to_string()
    .starts_with("frame 1: "));
}

#[test]
fn seeking_to_a_frame_that_is_no_seek_point() {
    let mut dec = Decoder::from_parts(clip(BasisMode::Derived), &mesh().0, &mesh().1).unwrap();
    assert_eq!(dec.seek_points(), vec![0, 1, 3, 6]);
    match dec.seek(2) {
        Err(e) => names(
            &assert_kind!(
                e,
                DecodeError::BadValue {
                    what: "seek target",
                    ..
                }
            ),
            "frame 2",
        ),
        Ok(()) => panic!("seek to frame 2 accepted"),
    }
}

// ---- the container: GLB, glTF JSON, buffers, accessors ----

fn glb() -> &'static [u8] {
    static G: OnceLock<Vec<u8>> = OnceLock::new();
    G.get_or_init(|| {
        let record = StreamRecord {
            name: "bend".into(),
            bytes: clip(BasisMode::Derived).to_vec(),
            frame_count: FRAMES,
            frame_rate: 24.0,
            vertex_count: 20,
            basis: BasisMode::Derived,
            extras: None,
        };
        to_glb_bytes(&mesh().0, &mesh().1, &[record]).unwrap()
    })
}

/// The GLB's JSON and BIN chunk.
fn doc() -> (Value, Vec<u8>) {
    let (json, bin) = parse_glb(glb()).unwrap();
    (json, bin.unwrap().to_vec())
}

fn open_doc_err(json: &Value, bin: &[u8]) -> DecodeError {
    match Decoder::open(json, &[bin], 0) {
        Ok(_) => panic!("hostile document accepted"),
        Err(e) => e,
    }
}

fn glb_err(bytes: &[u8]) -> DecodeError {
    match parse_glb(bytes) {
        Ok(_) => panic!("hostile GLB accepted"),
        Err(e) => e,
    }
}

#[test]
fn the_genuine_glb_decodes() {
    let (json, bin) = doc();
    assert_eq!(
        Decoder::open(&json, &[&bin], 0)
            .unwrap()
            .decode_all()
            .unwrap()
            .len(),
        FRAMES
    );
    // Byte offsets the tests below rely on: positions at 0, indices at 480 (u16).
    assert_eq!(json["bufferViews"][0]["byteOffset"], json!(0));
    assert_eq!(json["bufferViews"][2]["byteOffset"], json!(480));
    assert_eq!(json["accessors"][2]["componentType"], json!(5123));
}

#[test]
fn a_damaged_glb_container() {
    let g = glb();
    let mut b = g.to_vec();
    b[0] = b'x';
    names(
        &assert_kind!(
            glb_err(&b),
            DecodeError::BadValue {
                what: "GLB magic",
                ..
            }
        ),
        "is not \"glTF\"",
    );
    let mut b = g.to_vec();
    b[4] = 1;
    assert_kind!(
        glb_err(&b),
        DecodeError::BadValue {
            what: "GLB version",
            ..
        }
    );
    for n in [0, 11, 12, 100, g.len() - 1] {
        assert_kind!(glb_err(&g[..n]), DecodeError::Truncated { .. });
    }
    let mut b = g.to_vec();
    b[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    assert_kind!(
        glb_err(&b),
        DecodeError::BadCount {
            what: "GLB chunk length",
            ..
        }
    );
    let mut b = g.to_vec();
    b[20] = b'#';
    names(
        &assert_kind!(glb_err(&b), DecodeError::Json(_)),
        "GLB JSON chunk",
    );
}

#[test]
fn a_buffer_view_past_its_buffer() {
    let (mut json, bin) = doc();
    json["bufferViews"][3]["byteLength"] = json!(100_000);
    let e = open_doc_err(&json, &bin);
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "bufferView end (past its buffer)",
            value: 100_624,
            ..
        }
    );
    let (mut json, bin) = doc();
    json["bufferViews"][3]["byteOffset"] = json!(u64::MAX);
    assert_kind!(
        open_doc_err(&json, &bin),
        DecodeError::BadCount {
            what: "bufferView end",
            ..
        }
    );
    let (mut json, bin) = doc();
    json["extensions"]["EXT_spectral_animation"]["streams"][0]["bufferView"] = json!(9);
    assert_kind!(
        open_doc_err(&json, &bin),
        DecodeError::BadCount {
            what: "bufferView",
            value: 9,
            limit: 4
        }
    );
    // A buffer that declares more bytes than the BIN chunk holds.
    let (mut json, bin) = doc();
    json["buffers"][0]["byteLength"] = json!(bin.len() + 4);
    match resolve_buffers(&json, Some(&bin), |_, _| unreachable!()) {
        Err(e) => {
            assert_kind!(
                e,
                DecodeError::BadCount {
                    what: "buffer byteLength (more than the data present)",
                    ..
                }
            );
        }
        Ok(_) => panic!("buffer longer than its data accepted"),
    }
}

#[test]
fn accessor_counts_larger_than_the_bytes() {
    let (mut json, bin) = doc();
    json["accessors"][0]["count"] = json!(1000);
    json["extensions"]["EXT_spectral_animation"]["streams"][0]["vertexCount"] = json!(1000);
    let e = open_doc_err(&json, &bin);
    assert_kind!(
        e,
        DecodeError::BadCount {
            what: "accessor extent (past its bufferView)",
            limit: 240,
            ..
        }
    );
    let (mut json, bin) = doc();
    json["accessors"][2]["count"] = json!(u64::MAX);
    assert_kind!(open_doc_err(&json, &bin), DecodeError::BadCount { .. });
    // The descriptor's vertexCount disagrees with the POSITION accessor.
    let (mut json, bin) = doc();
    json["extensions"]["EXT_spectral_animation"]["streams"][0]["vertexCount"] = json!(21);
    names(
        &assert_kind!(
            open_doc_err(&json, &bin),
            DecodeError::BadValue {
                what: "vertexCount",
                ..
            }
        ),
        "stream 0",
    );
    // The descriptor's frameCount disagrees with the stream.
    let (mut json, bin) = doc();
    json["extensions"]["EXT_spectral_animation"]["streams"][0]["frameCount"] = json!(8);
    names(
        &assert_kind!(
            open_doc_err(&json, &bin),
            DecodeError::BadValue {
                what: "stream descriptor",
                ..
            }
        ),
        "8 frames",
    );
    let (json, bin) = doc();
    match Decoder::open(&json, &[&bin], 1) {
        Err(e) => {
            assert_kind!(
                e,
                DecodeError::BadCount {
                    what: "stream index",
                    value: 1,
                    limit: 1
                }
            );
        }
        Ok(_) => panic!("stream 1 of 1 opened"),
    }
}

#[test]
fn indices_out_of_range_and_nan_inf_positions() {
    let (json, mut bin) = doc();
    bin[480 + 6..480 + 8].copy_from_slice(&20u16.to_le_bytes());
    let e = open_doc_err(&json, &bin);
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "vertex index",
                ..
            }
        ),
        "index 3 is 20, vertex count is 20",
    );
    let (json, mut bin) = doc();
    bin[12 * 5 + 4..12 * 5 + 8].copy_from_slice(&f32::NAN.to_le_bytes());
    let e = open_doc_err(&json, &bin);
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "POSITION",
                ..
            }
        ),
        "vertex 5 component 1 is NaN",
    );
    let (json, mut bin) = doc();
    bin[8..12].copy_from_slice(&f32::NEG_INFINITY.to_le_bytes());
    let e = open_doc_err(&json, &bin);
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "POSITION",
                ..
            }
        ),
        "vertex 0 component 2 is -inf",
    );
    // frameRate beyond f32: +Inf once stored.
    let (mut json, bin) = doc();
    json["extensions"]["EXT_spectral_animation"]["streams"][0]["frameRate"] = json!(1e300);
    assert_kind!(
        open_doc_err(&json, &bin),
        DecodeError::BadValue {
            what: "frameRate",
            ..
        }
    );
    let (mut json, bin) = doc();
    json["extensions"]["EXT_spectral_animation"]["streams"][0]["basis"] = json!("guess");
    names(
        &assert_kind!(
            open_doc_err(&json, &bin),
            DecodeError::BadValue { what: "basis", .. }
        ),
        "\"guess\"",
    );
    let (mut json, bin) = doc();
    json["extensions"]["EXT_spectral_animation"]["streams"][0]["mesh"] = json!(3);
    assert_kind!(
        open_doc_err(&json, &bin),
        DecodeError::BadCount {
            what: "mesh",
            value: 3,
            limit: 1
        }
    );
    let (mut json, bin) = doc();
    json["meshes"][0]["primitives"][0]["mode"] = json!(1);
    assert_kind!(
        open_doc_err(&json, &bin),
        DecodeError::BadValue {
            what: "primitive mode",
            ..
        }
    );
}

#[test]
fn the_stream_inside_a_glb_is_checked_like_a_bare_stream() {
    // The stream's magic altered in the BIN chunk, re-packed as a GLB: the same error kind
    // as the bare stream gives.
    let (json, mut bin) = doc();
    let off = json["bufferViews"][3]["byteOffset"].as_u64().unwrap() as usize;
    bin[off] = b'Z';
    let g = encode_glb(&json, &bin).unwrap();
    let (json, b) = parse_glb(&g).unwrap();
    match Decoder::open(&json, &[b.unwrap()], 0) {
        Err(e) => {
            assert_kind!(e, DecodeError::BadMagic { what: "stream" });
        }
        Ok(_) => panic!("stream with bad magic opened"),
    }
}

#[test]
fn bad_data_uris() {
    let e = decode_data_uri("data:application/octet-stream;base64,AA*A").unwrap_err();
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "data URI",
                ..
            }
        ),
        "invalid base64 character at 2",
    );
    let e = decode_data_uri("data:application/octet-stream,AAAA").unwrap_err();
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "data URI",
                ..
            }
        ),
        "only base64",
    );
}

#[test]
fn the_committed_fuzz_seeds_still_decode() {
    // The seeds (fuzz/corpus) are real streams for the fixture mesh; if a format change makes
    // them stale, regenerate them: `cargo run --release -p sac-bench --bin fuzz_seeds`.
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus");
    let mut seen = 0;
    for entry in std::fs::read_dir(dir.join("stream")).unwrap() {
        let bytes = std::fs::read(entry.unwrap().path()).unwrap();
        let frames = Decoder::from_parts(&bytes, &mesh().0, &mesh().1)
            .expect(
                "seed stream opens (regenerate: cargo run --release -p sac-bench --bin fuzz_seeds)",
            )
            .decode_all()
            .expect("seed stream decodes");
        assert!(frames.len() > 2);
        seen += 1;
    }
    for entry in std::fs::read_dir(dir.join("glb")).unwrap() {
        let bytes = std::fs::read(entry.unwrap().path()).unwrap();
        let (json, bin) = parse_glb(&bytes).unwrap();
        let frames = Decoder::open(&json, &[bin.unwrap()], 0)
            .expect(
                "seed GLB opens (regenerate: cargo run --release -p sac-bench --bin fuzz_seeds)",
            )
            .decode_all()
            .expect("seed GLB decodes");
        assert!(frames.len() > 2);
        seen += 1;
    }
    assert_eq!(seen, 12, "6 stream and 6 GLB seeds");
}

/// The optional stream property `normals` (schema/README.md, "Normals"): a string, one of
/// "computed" / "morphTargets"; "morphTargets" only on a primitive with NORMAL, NORMAL targets
/// and no POSITION target (else a client would morph the positions on top of the frames).
#[test]
fn a_bad_normals_property() {
    let (json, bin) = doc();
    let with = |normals: Value, targets: Option<Value>| {
        let mut j = json.clone();
        j["extensions"]["EXT_spectral_animation"]["streams"][0]["normals"] = normals;
        if let Some(t) = targets {
            j["meshes"][0]["primitives"][0]["targets"] = t;
        }
        j
    };
    let normal = json["meshes"][0]["primitives"][0]["attributes"]["NORMAL"].clone();
    assert!(normal.is_u64(), "the container's mesh has NORMAL");
    for bad in [
        json!(1),
        json!("smooth"),
        json!(null),
        json!(["morphTargets"]),
    ] {
        let j = with(bad.clone(), None);
        names(
            &assert_kind!(
                open_doc_err(&j, &bin),
                DecodeError::BadValue {
                    what: "normals",
                    ..
                }
            ),
            "expected \"computed\" or \"morphTargets\"",
        );
        assert!(stream_descriptors(&j).is_err(), "{bad}");
    }
    // morphTargets without NORMAL targets, or with a POSITION target
    let position = json["meshes"][0]["primitives"][0]["attributes"]["POSITION"].clone();
    for targets in [
        None,
        Some(json!([{"POSITION": position}])),
        Some(json!([{"NORMAL": normal, "POSITION": position}])),
    ] {
        let j = with(json!("morphTargets"), targets);
        names(
            &assert_kind!(
                open_doc_err(&j, &bin),
                DecodeError::BadValue {
                    what: "normals",
                    ..
                }
            ),
            "needs a primitive with a NORMAL attribute",
        );
    }
    let mut j = with(json!("morphTargets"), Some(json!([{"NORMAL": normal}])));
    j["meshes"][0]["primitives"][0]["attributes"]
        .as_object_mut()
        .unwrap()
        .remove("NORMAL");
    assert!(open_doc_err(&j, &bin).to_string().contains("NORMAL false"));
    // the valid forms
    let j = with(json!("morphTargets"), Some(json!([{"NORMAL": normal}])));
    assert_eq!(
        stream_descriptors(&j).unwrap()[0].normals,
        NormalSource::MorphTargets
    );
    assert_eq!(
        Decoder::open(&j, &[&bin], 0)
            .unwrap()
            .decode_all()
            .unwrap()
            .len(),
        FRAMES
    );
    let j = with(json!("computed"), None);
    assert_eq!(
        stream_descriptors(&j).unwrap()[0].normals,
        NormalSource::Computed
    );
    assert_eq!(
        stream_descriptors(&json).unwrap()[0].normals,
        NormalSource::Computed
    );
}

/// The grid clip with a 3-component trajectory residual layer at the end of the stream.
fn trajectory_clip() -> &'static [u8] {
    static T: OnceLock<Vec<u8>> = OnceLock::new();
    T.get_or_init(|| {
        let plain = clip(BasisMode::Derived);
        let (h, _) = header(plain);
        assert!(!h.trajectory_residual);
        encode_grid(EncoderOptions {
            bases: 8,
            refresh_interval: 3,
            trajectory_components: 3,
            ..Default::default()
        })
    })
}

#[test]
fn a_damaged_trajectory_residual_layer() {
    let good = trajectory_clip();
    let (h, _) = header(good);
    assert!(h.trajectory_residual);
    Decoder::from_parts(good, &mesh().0, &mesh().1)
        .expect("genuine layer opens")
        .decode_all()
        .expect("genuine layer decodes");
    // the neighbour-prediction flag (bit 4, with bit 5 cleared: it needs bit 4) and the
    // contexts flag (bit 5, where bit 4 is set) toggled: the coefficients change, so the
    // frames do, but the layer still decodes to finite frames or fails cleanly
    let genuine = Decoder::from_parts(good, &mesh().0, &mesh().1)
        .unwrap()
        .decode_all()
        .unwrap();
    let flags = u16::from_le_bytes([good[6], good[7]]);
    let mut toggles = vec![(flags ^ 16) & !32];
    if flags & 16 != 0 {
        toggles.push(flags ^ 32);
    }
    for f in toggles {
        let mut b = good.to_vec();
        b[6..8].copy_from_slice(&f.to_le_bytes());
        if let Ok(frames) = Decoder::from_parts(&b, &mesh().0, &mesh().1)
            .expect("the flag alone does not break the header")
            .decode_all()
        {
            assert_ne!(
                frames, genuine,
                "flags {flags:#x} → {f:#x} change the layer"
            );
            assert!(frames.iter().flatten().flatten().all(|x| x.is_finite()));
        }
    }
    // where the layer starts: the plain clip's segments end at the same offset when the
    // spectral part is the same (the layer does not change it)
    let plain = clip(BasisMode::Derived);
    let start = plain.len();
    assert_eq!(&good[8..start], &plain[8..], "spectral part differs");
    // the flag without a layer (the other flags kept)
    let mut b = plain.to_vec();
    let flags = u16::from_le_bytes([b[6], b[7]]) | 2;
    b[6..8].copy_from_slice(&flags.to_le_bytes());
    names(
        &assert_kind!(open_err(&b), DecodeError::Truncated { .. }),
        "trajectory residual length",
    );
    // every truncation inside the layer
    for len in start..good.len() {
        assert_kind!(open_err(&good[..len]), DecodeError::Truncated { .. });
    }
    let layer = start + 4;
    let patch = |off: usize, v: [u8; 4]| {
        let mut b = good.to_vec();
        b[layer + off..layer + off + 4].copy_from_slice(&v);
        b
    };
    let u = |x: u32| x.to_le_bytes();
    let dim = u32::from_le_bytes(good[layer..layer + 4].try_into().unwrap());
    assert_eq!(dim as usize, 3 * (FRAMES - 1));
    // a layer sized for another clip
    names(&open_err(&patch(0, u(dim + 3))), "trajectory residual size");
    names(&open_err(&patch(4, u(1 << 30))), "trajectory residual size");
    // components 0 and beyond the matrix
    names(&open_err(&patch(8, u(0))), "PCA components");
    names(&open_err(&patch(8, u(dim + 1))), "PCA components");
    // non-finite and non-positive steps
    for q in [f32::NAN, f32::INFINITY, 0.0, -1.0] {
        names(&open_err(&patch(12, q.to_le_bytes())), "PCA step");
    }
    // a huge step makes the residual leave the f32 range: a frame error, never Inf output
    let (frame, e) = frame_err(&patch(12, 1e38f32.to_le_bytes()));
    assert!(frame >= 1, "frame {frame}");
    names(&e, "f32 range");
}

/// The grid clip with a frequency slope of 1 quarter (flags bit 2, an i8 at offset 76).
fn slope_clip() -> &'static [u8] {
    static S: OnceLock<Vec<u8>> = OnceLock::new();
    S.get_or_init(|| {
        encode_grid(EncoderOptions {
            bases: 8,
            refresh_interval: 3,
            frequency_slope: 1,
            ..Default::default()
        })
    })
}

#[test]
fn a_bad_frequency_slope() {
    let bytes = slope_clip();
    let flags = u16::from_le_bytes([bytes[6], bytes[7]]);
    assert_eq!(flags & 4, 4, "a slope sets flags bit 2");
    let (h, header_end) = header(bytes);
    assert_eq!(h.quant.frequency_slope, 1);
    assert_eq!(
        header(clip(BasisMode::Derived)).1 + 1,
        header_end,
        "one byte more"
    );
    Decoder::from_parts(bytes, &mesh().0, &mesh().1)
        .expect("opens")
        .decode_all()
        .expect("the genuine slope clip decodes");
    let e = open_err(&bytes[..76]);
    names(
        &assert_kind!(e, DecodeError::Truncated { .. }),
        "frequency slope",
    );
    for e in [0i8, 9, -9, i8::MIN] {
        let mut b = bytes.to_vec();
        b[76] = e as u8;
        names(
            &assert_kind!(
                open_err(&b),
                DecodeError::BadValue {
                    what: "frequency slope",
                    ..
                }
            ),
            &format!("{e} quarters"),
        );
    }
    // the flag cleared: the slope byte is read as the first band start (1, not 0)
    let mut b = bytes.to_vec();
    b[6..8].copy_from_slice(&(flags & !4).to_le_bytes());
    assert_kind!(
        open_err(&b),
        DecodeError::BadValue {
            what: "band start",
            ..
        }
    );
    // any slope the format holds round-trips through the header and decodes
    let b = edit_header(BasisMode::Derived, |h| h.quant.frequency_slope = -8);
    assert_eq!(header(&b).0.quant.frequency_slope, -8);
    Decoder::from_parts(&b, &mesh().0, &mesh().1)
        .expect("opens")
        .decode_all()
        .expect("a different slope is only other frames, not an error");
}

#[test]
fn bad_rigid_references() {
    // the grid is one component: a single "no reference" entry is a valid (useless) header
    let b = edit_header(BasisMode::Derived, |h| h.rigid_references = vec![[0, 0]]);
    let flags = u16::from_le_bytes([b[6], b[7]]);
    assert_eq!(flags & 8, 8, "references set flags bit 3");
    Decoder::from_parts(&b, &mesh().0, &mesh().1)
        .expect("opens")
        .decode_all()
        .expect("a reference-free entry changes nothing");
    // one entry per component: two for a one-component mesh is refused at open
    let b = edit_header(BasisMode::Derived, |h| h.rigid_references = vec![[0, 0]; 2]);
    names(
        &assert_kind!(open_err(&b), DecodeError::BadCount { .. }),
        "rigid references",
    );
    // a component may refer only to an earlier one, at most MAX_REFERENCE_DISTANCE back
    for refs in [vec![[1, 0]], vec![[0, 0], [0, 3]]] {
        let b = edit_header(BasisMode::Derived, |h| h.rigid_references = refs.clone());
        names(
            &assert_kind!(
                open_err(&b),
                DecodeError::BadValue {
                    what: "rigid reference",
                    ..
                }
            ),
            "component",
        );
    }
    // more components than the grid's vertices: read the header of a larger (claimed) mesh
    let mut far = vec![[0u32, 0]; 70];
    far[69] = [1, 0];
    let b = edit_header(BasisMode::Derived, |h| {
        h.vertex_count = 100;
        h.rigid_references = far;
    });
    let e = StreamHeader::read(&mut Reader::new(&b)).expect_err("69 components back");
    names(
        &assert_kind!(
            e,
            DecodeError::BadValue {
                what: "rigid reference",
                ..
            }
        ),
        "component 69 refers to 1",
    );
    let b = edit_header(BasisMode::Derived, |h| {
        h.rigid_references = vec![[0, 0]; 21]
    });
    assert_kind!(
        open_err(&b),
        DecodeError::BadCount {
            what: "rigid reference count",
            ..
        }
    );
    // the flag set without the list: the segment count is read as the reference count and
    // the list runs into the segments, or the count exceeds the vertices
    let bytes = clip(BasisMode::Derived);
    let mut b = bytes.to_vec();
    let flags = u16::from_le_bytes([b[6], b[7]]) | 8;
    b[6..8].copy_from_slice(&flags.to_le_bytes());
    Decoder::from_parts(&b, &mesh().0, &mesh().1)
        .err()
        .expect("a flag without its list is refused");
    // truncated inside the list
    let b = edit_header(BasisMode::Derived, |h| h.rigid_references = vec![[0, 0]]);
    let (_, end) = header(&b);
    assert_kind!(open_err(&b[..end - 1]), DecodeError::Truncated { .. });
}
