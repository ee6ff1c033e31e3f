//! Determinism: the same input encodes to the same bytes — twice in a row,
//! and on one thread or two at once — and the same file decodes to bit-identical frames.
//! (Native vs WebAssembly agreement is tested on the `web` side.)
//!
//! Threads: the encoder and decoder run no threads of their own — every faer call is
//! `Par::Seq`, and faer is built without its `rayon` feature — so there is no thread-count
//! option to vary. What two threads can still change is shared state (a global parallelism
//! setting, a cache, a timing-dependent choice); the tests below encode and decode on two
//! threads at once and compare with a lone run, and `no_thread_pool_in_the_dependency_tree`
//! fails if a thread pool enters the build, so that these tests get a thread-count option.

use std::path::PathBuf;

use gltf_sac::encode::{encode, EncoderOptions};
use gltf_sac::input::{self, Sequence};
use sac_decoder::stream::{BasisMode, Decoder};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sample(obj: &str, cache: &str) -> Sequence {
    let r = root().join("samples");
    input::load(Some(&r.join(obj)), r.join(cache).to_str().unwrap()).expect("bundled sample")
}

fn opts(basis: BasisMode) -> EncoderOptions {
    EncoderOptions {
        bases: 40,
        basis,
        ..Default::default()
    }
}

fn encode_bytes(seq: &Sequence, o: &EncoderOptions) -> Vec<u8> {
    encode(seq, o, |_, _| {}).expect("sample encodes").bytes
}

fn decode(bytes: &[u8], seq: &Sequence) -> Vec<Vec<[u32; 3]>> {
    Decoder::from_parts(bytes, &seq.frames[0], &seq.triangles)
        .expect("opens")
        .decode_all()
        .expect("decodes")
        .into_iter()
        .map(|f| f.into_iter().map(|p| p.map(f32::to_bits)).collect())
        .collect()
}

#[test]
fn encoding_twice_gives_identical_bytes() {
    for (obj, cache, basis) in [
        ("twist.obj", "twist.pc2", BasisMode::Derived),
        ("wave.obj", "wave.mdd", BasisMode::Embedded),
    ] {
        let seq = sample(obj, cache);
        let a = encode_bytes(&seq, &opts(basis));
        let b = encode_bytes(&seq, &opts(basis));
        assert!(a.len() > 100, "{obj}: a real stream");
        assert!(a == b, "{obj} ({basis}): two encodes differ");
    }
}

#[test]
fn one_thread_and_two_threads_give_identical_bytes() {
    let twist = sample("twist.obj", "twist.pc2");
    let wave = sample("wave.obj", "wave.mdd");
    let o = opts(BasisMode::Derived);
    let alone = (encode_bytes(&twist, &o), encode_bytes(&wave, &o));
    // The same two encodes on two threads at once (the machine has 2 cores).
    let (t, w) = std::thread::scope(|s| {
        let t = s.spawn(|| encode_bytes(&twist, &o));
        let w = s.spawn(|| encode_bytes(&wave, &o));
        (t.join().unwrap(), w.join().unwrap())
    });
    assert!(
        alone.0 == t,
        "twist: encoding beside another thread changed the bytes"
    );
    assert!(
        alone.1 == w,
        "wave: encoding beside another thread changed the bytes"
    );
    // And the same input on both threads at once.
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(|| encode_bytes(&twist, &o));
        let b = s.spawn(|| encode_bytes(&twist, &o));
        (a.join().unwrap(), b.join().unwrap())
    });
    assert!(
        a == alone.0 && b == alone.0,
        "twist on two threads at once differs"
    );
}

#[test]
fn decoding_twice_gives_bit_identical_frames() {
    for (obj, cache, basis) in [
        ("twist.obj", "twist.pc2", BasisMode::Derived),
        ("wave.obj", "wave.mdd", BasisMode::Embedded),
    ] {
        let seq = sample(obj, cache);
        let bytes = encode_bytes(&seq, &opts(basis));
        let first = decode(&bytes, &seq);
        assert_eq!(first.len(), seq.frames.len());
        assert!(
            first == decode(&bytes, &seq),
            "{obj}: second decode differs"
        );
        let (a, b) = std::thread::scope(|s| {
            let a = s.spawn(|| decode(&bytes, &seq));
            let b = s.spawn(|| decode(&bytes, &seq));
            (a.join().unwrap(), b.join().unwrap())
        });
        assert!(
            a == first && b == first,
            "{obj}: decodes on two threads differ"
        );
    }
}

#[test]
fn a_seek_gives_the_same_bits_as_decoding_through() {
    let seq = sample("twist.obj", "twist.pc2");
    let bytes = encode_bytes(&seq, &opts(BasisMode::Derived));
    let through = decode(&bytes, &seq);
    let mut dec = Decoder::from_parts(&bytes, &seq.frames[0], &seq.triangles).unwrap();
    let points = dec.seek_points();
    assert!(
        points.len() > 2,
        "the sample has refresh frames: {points:?}"
    );
    for &p in points.iter().rev() {
        dec.seek(p).unwrap();
        let f = dec.next_frame().unwrap().unwrap();
        let bits: Vec<[u32; 3]> = f.into_iter().map(|p| p.map(f32::to_bits)).collect();
        assert!(bits == through[p], "frame {p} after a seek differs");
    }
}

#[test]
fn no_thread_pool_in_the_dependency_tree() {
    let lock = std::fs::read_to_string(root().join("Cargo.lock")).unwrap();
    assert!(lock.contains("name = \"faer\""), "Cargo.lock read");
    for pool in ["rayon", "rayon-core", "threadpool"] {
        assert!(
            !lock.contains(&format!("name = \"{pool}\"")),
            "{pool} is now a dependency: give the encoder an explicit thread count and make \
             tests/determinism.rs compare 1 and 2 threads through it"
        );
    }
}
