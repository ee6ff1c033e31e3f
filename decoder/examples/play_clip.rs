//! The engine API end to end: open a GLB, list its clips and the primitives they drive, open a
//! player (the basis cost), stream every frame into one reused buffer with normals, then seek.
//!
//!     cargo run --release -p sac-decoder --example play_clip -- out/twist.glb
//!     cargo run --release -p sac-decoder --example play_clip -- FILE.glb --clip 0 \
//!         --dump frames.f32 --json timing.json
//!
//! `--dump` writes every frame's positions (frame 0 first; f32 little-endian, x y z per
//! vertex in glTF vertex order), then every frame's normals, the reference the web tests
//! compare the WebAssembly decoder with. `--json` writes the timings: open (basis + solver
//! factorization) in seconds and the mean decode time per frame in milliseconds.

use sac_decoder::engine::Asset;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut path = None;
    let (mut clip, mut dump, mut json) = (0usize, None, None);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--clip" => clip = args.next().ok_or("--clip N")?.parse()?,
            "--dump" => dump = Some(args.next().ok_or("--dump FILE")?),
            "--json" => json = Some(args.next().ok_or("--json FILE")?),
            _ if path.is_none() => path = Some(a),
            _ => return Err(format!("unexpected argument {a}").into()),
        }
    }
    let path = path.ok_or("usage: play_clip FILE.glb [--clip N] [--dump F] [--json F]")?;
    let bytes = std::fs::read(&path)?;
    let asset = Asset::from_glb(&bytes)?;
    for (i, c) in asset.clips().iter().enumerate() {
        println!(
            "clip {i} \"{}\": mesh {} primitive {} node {:?}, {} frames (playback from {}) at \
             {} fps ({:.3} s), {} vertices ({} coded), {} basis",
            c.name,
            c.mesh,
            c.primitive,
            c.node,
            c.frame_count,
            c.first_frame,
            c.frame_rate,
            c.duration(),
            c.vertex_count,
            c.codec_vertex_count,
            c.basis
        );
    }
    let t = Instant::now();
    let mut player = asset.player(clip)?;
    let open_s = t.elapsed().as_secs_f64();
    let n = 3 * player.vertex_count();
    let (mut pos, mut nrm) = (vec![0f32; n], vec![0f32; n]);
    let (mut all_pos, mut all_nrm) = (Vec::new(), Vec::new());

    // Positions only, timed: what an engine pays per frame (normals are an option).
    let t = Instant::now();
    let mut frames = 0usize;
    while player.next_frame_into(&mut pos, None)?.is_some() {
        frames += 1;
    }
    let ms_per_frame = t.elapsed().as_secs_f64() * 1e3 / (frames.max(2) - 1) as f64;

    // Again from the start with normals, keeping everything for --dump.
    player.frame_into(0, &mut pos, Some(&mut nrm))?;
    loop {
        all_pos.extend_from_slice(&pos);
        all_nrm.extend_from_slice(&nrm);
        if player.next_frame_into(&mut pos, Some(&mut nrm))?.is_none() {
            break;
        }
    }
    println!(
        "clip {clip}: opened in {open_s:.3} s, {frames} frames, {ms_per_frame:.3} ms/frame \
         (positions), seek points {:?}",
        player.seek_points()
    );
    // Random access lands on the same frame as sequential decoding.
    let last = player.frame_count() - 1;
    let mid = last / 2;
    player.frame_into(mid, &mut pos, None)?;
    let same = pos == all_pos[mid * n..(mid + 1) * n];
    println!(
        "seek to frame {mid}: {}",
        if same {
            "identical to sequential"
        } else {
            "DIFFERS"
        }
    );
    if !same {
        return Err("random access differs from sequential decoding".into());
    }
    if let Some(d) = dump {
        let mut out = Vec::with_capacity(4 * (all_pos.len() + all_nrm.len()));
        for x in all_pos.iter().chain(&all_nrm) {
            out.extend_from_slice(&x.to_le_bytes());
        }
        std::fs::write(&d, out)?;
        println!("wrote {d}");
    }
    if let Some(j) = json {
        let v = serde_json::json!({
            "file": path, "clip": clip, "frames": frames,
            "vertexCount": player.vertex_count(),
            "basis": player.info().basis.as_str(),
            "openSeconds": open_s, "msPerFrame": ms_per_frame,
        });
        std::fs::write(&j, v.to_string())?;
    }
    Ok(())
}
