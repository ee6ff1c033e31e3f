//! Every classic sequence of the third-party data (SAC_DATA) stays bounded at the default
//! settings.

use gltf_sac::encode::{encode, EncoderOptions};
use gltf_sac::input;
use gltf_sac::metrics;
use sac_decoder::stream::Decoder;

#[test]
#[ignore = "needs SAC_DATA"]
fn every_sequence_stays_bounded_at_default_settings() {
    for name in ["chicken-crossing", "dance", "cow", "horse-collapse"] {
        let d = sac_testdata::require(format!("sequences/{name}"));
        let obj = d.join(format!("{name}.ref.obj"));
        let pc2 = d.join(format!("{name}.pc2"));
        let seq = input::load(Some(&obj), pc2.to_str().unwrap()).unwrap();
        let opts = EncoderOptions::default();
        let enc = encode(&seq, &opts, |_, _| {}).unwrap();
        let frames = Decoder::from_parts(&enc.bytes, &seq.frames[0], &seq.triangles)
            .unwrap()
            .decode_all()
            .unwrap();
        let diag = metrics::bbox_diagonal(&seq.frames[0]);
        let worst = metrics::frame_max_errors(&seq.frames, &frames)
            .into_iter()
            .fold(0.0, f64::max)
            / diag;
        let dist = metrics::distortion(&seq.frames, &frames, &seq.triangles);
        let bpvf = enc.bytes.len() as f64 * 8.0
            / (seq.frames[0].len() as f64 * (seq.frames.len() - 1) as f64);
        println!("{name}: {} frames, bpvf {bpvf:.3}, KG {:.3} %, STED {:.4}, worst frame max error {worst:.4} of the diagonal", seq.frames.len(), dist.kg, dist.sted);
        assert!(
            worst <= 0.05,
            "{name}: a frame has max error {worst} of the diagonal"
        );
        assert!(
            dist.kg.is_finite() && dist.kg < 5.0,
            "{name}: KG {}",
            dist.kg
        );
    }
}
