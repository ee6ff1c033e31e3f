//! Writes the generated Alembic samples (`gltf_sac::input::alembic::write::samples`, made by
//! the project's own Ogawa writer) into `samples/alembic/`, and the fuzz target's seeds
//! (`write::fuzz_seeds`) into `fuzz/corpus/alembic/`.
//!
//!     cargo run -p sac-bench --bin make_abc_samples [-- SAMPLES_DIR [SEEDS_DIR]]

use gltf_sac::input::alembic::write;

fn main() -> std::io::Result<()> {
    let mut args = std::env::args().skip(1);
    let samples = args.next().unwrap_or_else(|| "samples/alembic".to_string());
    let seeds = args
        .next()
        .unwrap_or_else(|| "fuzz/corpus/alembic".to_string());
    for (dir, files) in [(samples, write::samples()), (seeds, write::fuzz_seeds())] {
        std::fs::create_dir_all(&dir)?;
        for (name, bytes) in files {
            let path = std::path::Path::new(&dir).join(name);
            std::fs::write(&path, &bytes)?;
            println!("{}: {} bytes", path.display(), bytes.len());
        }
    }
    Ok(())
}
