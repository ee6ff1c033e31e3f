//! The one place that says where the third-party test and benchmark data lives.
//!
//! The data (Khronos and three.js glTF samples, the classic dynamic-mesh sequences, Alembic
//! archives) is not part of the repository: each file keeps its own licence. Its root is the
//! environment variable [`ENV`] (`SAC_DATA`), by default `../shared/data` beside the workspace
//! root. Tests that need it are `#[ignore = "needs SAC_DATA"]` so that `cargo test` counts them
//! as ignored, not passed, where the data is absent; `cargo test -- --ignored` runs them and
//! [`require`] fails them with a clear message if the data is missing.

use std::path::{Path, PathBuf};

/// The environment variable naming the data root.
pub const ENV: &str = "SAC_DATA";

/// The data root: `$SAC_DATA`, or `../shared/data` relative to the workspace root.
pub fn root() -> PathBuf {
    match std::env::var_os(ENV) {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"),
    }
}

/// `rel` under the data root, if it exists.
pub fn find(rel: impl AsRef<Path>) -> Option<PathBuf> {
    let p = root().join(rel);
    p.exists().then_some(p)
}

/// `rel` under the data root; panics naming the path and the setting when it is absent
/// (for tests that were asked to run on the data, i.e. `--ignored`).
pub fn require(rel: impl AsRef<Path>) -> PathBuf {
    let rel = rel.as_ref();
    find(rel).unwrap_or_else(|| {
        panic!(
            "{} not found under the data root {} (set {ENV} to the folder holding khronos/, \
             threejs/, sequences/)",
            rel.display(),
            root().display()
        )
    })
}
