//! Fuzz target: the stream parser and frame decoder. Input = the bytes of one
//! `EXT_spectral_animation` stream (schema/README.md "Bitstream"), decoded against the fixed
//! base mesh of `sac_decoder_fuzz::base_mesh`. Every error must be a `DecodeError`; a panic,
//! a non-finite output frame, an over-long run or an unbounded allocation is a finding.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sac_decoder::bitstream::Reader;
use sac_decoder::stream::{Decoder, StreamHeader};
use sac_decoder_fuzz::{base_mesh, Mesh, MAX_FRAMES_PER_INPUT};
use std::sync::OnceLock;

static MESH: OnceLock<Mesh> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    let (base, tris) = MESH.get_or_init(base_mesh);
    // The header parser on its own (it also runs inside from_parts).
    let _ = StreamHeader::read(&mut Reader::new(data));
    let Ok(mut dec) = Decoder::from_parts(data, base, tris) else {
        return;
    };
    let seeks = dec.seek_points();
    for (i, frame) in (&mut dec).take(MAX_FRAMES_PER_INPUT).enumerate() {
        match frame {
            Ok(f) => {
                assert_eq!(f.len(), base.len(), "frame {i} has the wrong vertex count");
                assert!(
                    f.iter().flatten().all(|x| x.is_finite()),
                    "frame {i} has a non-finite position"
                );
            }
            Err(_) => break,
        }
    }
    // Seeking to the last seek point, then one frame from there.
    if let Some(&s) = seeks.last() {
        if dec.seek(s).is_ok() {
            if let Some(Ok(f)) = dec.next_frame() {
                assert!(f.iter().flatten().all(|x| x.is_finite()));
            }
        }
    }
});
