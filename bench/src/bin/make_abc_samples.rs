//! Writes the generated Alembic samples (`gltf_sac::input::alembic::write::samples`, made by
//! the project's own Ogawa writer) into `samples/alembic/` or the folder given.
//!
//!     cargo run -p sac-bench --bin make_abc_samples [-- DIR]

fn main() -> std::io::Result<()> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "samples/alembic".to_string());
    std::fs::create_dir_all(&dir)?;
    for (name, bytes) in gltf_sac::input::alembic::write::samples() {
        let path = std::path::Path::new(&dir).join(name);
        std::fs::write(&path, &bytes)?;
        println!("{}: {} bytes", path.display(), bytes.len());
    }
    Ok(())
}
