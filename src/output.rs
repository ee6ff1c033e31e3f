//! Output files written safely: each file goes to a fresh temporary beside it, created
//! exclusively, synced, then renamed over the target. A failed run leaves an existing target
//! as it was and no temporary behind.
//!
//! Rules:
//! - The temporary is `.<NAME>.<pid>.<counter>.tmp` in the target's folder, created with
//!   `create_new` (`O_CREAT | O_EXCL`): a file or symlink already at that name is never opened
//!   or followed; the next counter is tried instead.
//! - A target that is a folder (or a symlink to one), or an existing FIFO, device or socket, is
//!   refused before anything is created.
//! - A target that is a symlink is replaced by the new file; the file it pointed to is not
//!   touched.
//! - Several files ([`write_files`], a `.gltf` and its `.bin`): every temporary is written
//!   before the first rename, and the renames run in the order given. Only a failing rename
//!   between two of them (not a failing write) can leave the earlier file new and the later
//!   one old.
//! - [`check_distinct`] refuses a target that is one of the inputs. For a `.gltf` target the
//!   `<stem>.bin` beside it is a target too: it is overwritten unless it is one of the
//!   inputs (a `.bin` left by an earlier run of the same output is simply replaced).

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why an output file was not written. Every message names the output path.
#[derive(Debug)]
pub enum OutputError {
    /// The path has no file name (`/`, `..`, empty).
    NoFileName { path: PathBuf },
    /// The target is an existing folder (or a symlink to one).
    IsDirectory { path: PathBuf },
    /// The target exists and is not a regular file (FIFO, device, socket).
    NotRegularFile { path: PathBuf },
    /// The target is the same file as `input` (same device and inode, or the same resolved
    /// path): writing would replace an input.
    SameAsInput { path: PathBuf, input: PathBuf },
    /// The target's metadata could not be read (other than "not found").
    Inspect { path: PathBuf, source: io::Error },
    /// No temporary file could be created beside the target.
    CreateTemp { path: PathBuf, source: io::Error },
    /// Writing or syncing the temporary `temp` failed (it has been removed).
    Write {
        path: PathBuf,
        temp: PathBuf,
        source: io::Error,
    },
    /// Renaming the temporary `temp` over the target failed (it has been removed).
    Rename {
        path: PathBuf,
        temp: PathBuf,
        source: io::Error,
    },
}

impl OutputError {
    /// The output path the error concerns.
    pub fn path(&self) -> &Path {
        match self {
            OutputError::NoFileName { path }
            | OutputError::IsDirectory { path }
            | OutputError::NotRegularFile { path }
            | OutputError::SameAsInput { path, .. }
            | OutputError::Inspect { path, .. }
            | OutputError::CreateTemp { path, .. }
            | OutputError::Write { path, .. }
            | OutputError::Rename { path, .. } => path,
        }
    }

    /// The message without the leading path.
    pub fn detail(&self) -> String {
        match self {
            OutputError::NoFileName { .. } => "output path has no file name".into(),
            OutputError::IsDirectory { .. } => {
                "output is a folder; give the output file's name".into()
            }
            OutputError::NotRegularFile { .. } => {
                "output exists and is not a regular file (a FIFO, device or socket); refusing to replace it".into()
            }
            OutputError::SameAsInput { input, .. } => format!(
                "output is the same file as the input {}; refusing to overwrite an input",
                input.display()
            ),
            OutputError::Inspect { source, .. } => format!("cannot inspect the output: {source}"),
            OutputError::CreateTemp { source, .. } => {
                format!("cannot create a temporary file beside the output: {source}")
            }
            OutputError::Write { temp, source, .. } => {
                format!("cannot write the temporary file {}: {source}", temp.display())
            }
            OutputError::Rename { temp, source, .. } => format!(
                "cannot replace the output with the temporary file {}: {source}",
                temp.display()
            ),
        }
    }

    /// The nearest [`io::ErrorKind`], for callers that report output errors as I/O errors.
    pub fn io_kind(&self) -> io::ErrorKind {
        match self {
            OutputError::NoFileName { .. } | OutputError::SameAsInput { .. } => {
                io::ErrorKind::InvalidInput
            }
            OutputError::IsDirectory { .. } | OutputError::NotRegularFile { .. } => {
                io::ErrorKind::AlreadyExists
            }
            OutputError::Inspect { source, .. }
            | OutputError::CreateTemp { source, .. }
            | OutputError::Write { source, .. }
            | OutputError::Rename { source, .. } => source.kind(),
        }
    }
}

impl std::fmt::Display for OutputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path().display(), self.detail())
    }
}

impl std::error::Error for OutputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            OutputError::Inspect { source, .. }
            | OutputError::CreateTemp { source, .. }
            | OutputError::Write { source, .. }
            | OutputError::Rename { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// `<stem>.bin` beside `path`, the stem being the file name up to its last dot; None when the
/// stem is missing or not UTF-8.
pub fn bin_sidecar(path: &Path) -> Option<PathBuf> {
    let stem = path.file_stem()?.to_str()?;
    Some(path.with_file_name(format!("{stem}.bin")))
}

/// The `.bin` a `.gltf` output (extension in any case) writes beside itself; None for other
/// outputs.
pub fn gltf_sidecar(out: &Path) -> Option<PathBuf> {
    if out.extension()?.eq_ignore_ascii_case("gltf") {
        bin_sidecar(out)
    } else {
        None
    }
}

/// Refuses an output that is the same file as any of `inputs`: same (device, inode) when both
/// exist, which sees through symlinks and hard links; else the same path after resolving
/// symlinks and `..`. For a `.gltf` output its `<stem>.bin` is checked the same way. Call it
/// with the input file and every buffer or image file the conversion reads.
pub fn check_distinct(out: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    let targets = std::iter::once(out.to_path_buf()).chain(gltf_sidecar(out));
    for target in targets {
        if let Some(&input) = inputs.iter().find(|i| same_file(&target, i)) {
            return Err(OutputError::SameAsInput {
                path: target,
                input: input.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Everything checkable before a conversion starts: [`check_target`] for `out` (and the `.bin`
/// of a `.gltf`), then [`check_distinct`] against `inputs`. Writing checks the targets again.
pub fn check_output(out: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    check_target(out)?;
    if let Some(bin) = gltf_sidecar(out) {
        check_target(&bin)?;
    }
    check_distinct(out, inputs)
}

fn same_file(a: &Path, b: &Path) -> bool {
    if let (Ok(x), Ok(y)) = (fs::metadata(a), fs::metadata(b)) {
        if let Some(same) = same_inode(&x, &y) {
            return same;
        }
    }
    resolved(a) == resolved(b)
}

#[cfg(unix)]
fn same_inode(x: &fs::Metadata, y: &fs::Metadata) -> Option<bool> {
    use std::os::unix::fs::MetadataExt;
    Some(x.dev() == y.dev() && x.ino() == y.ino())
}

#[cfg(not(unix))]
fn same_inode(_: &fs::Metadata, _: &fs::Metadata) -> Option<bool> {
    None
}

/// `path` with symlinks and `..` resolved; for a missing file, its resolved folder joined with
/// its name.
fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = fs::canonicalize(path) {
        return p;
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    match (fs::canonicalize(dir), path.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()),
    }
}

/// Refuses a target that cannot be replaced by a renamed file: no file name, an existing folder
/// (also through a symlink), an existing FIFO, device or socket.
pub fn check_target(path: &Path) -> Result<(), OutputError> {
    let path_buf = || path.to_path_buf();
    if path.file_name().is_none() {
        return Err(OutputError::NoFileName { path: path_buf() });
    }
    match fs::metadata(path) {
        Ok(m) if m.is_dir() => Err(OutputError::IsDirectory { path: path_buf() }),
        Ok(m) if !m.is_file() => Err(OutputError::NotRegularFile { path: path_buf() }),
        Ok(_) => Ok(()),
        // a dangling symlink is replaced like a missing file
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(OutputError::Inspect {
            path: path_buf(),
            source,
        }),
    }
}

/// Writes `bytes` to `path` atomically (see the module rules).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_files(&[(path, bytes)])
}

/// Writes several files: every target is checked, every temporary written, then the
/// temporaries are renamed in the order given (see the module rules).
pub fn write_files(files: &[(&Path, &[u8])]) -> Result<(), OutputError> {
    for (path, _) in files {
        check_target(path)?;
    }
    write_checked(files, &mut next_counter)
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

fn next_counter() -> u64 {
    COUNTER.fetch_add(1, Ordering::Relaxed)
}

/// Names tried before giving up on finding a free temporary name.
const TEMP_ATTEMPTS: usize = 64;

/// The temporary name for `target` with `counter`: `.<NAME>.<pid>.<counter>.tmp` beside it
/// (NAME cut to 100 characters so the name stays within file-name limits).
fn temp_path(target: &Path, counter: u64) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().chars().take(100).collect::<String>())
        .unwrap_or_default();
    target.with_file_name(format!(".{name}.{}.{counter}.tmp", std::process::id()))
}

/// A temporary file that is removed when dropped, unless it was renamed.
struct Temp {
    path: PathBuf,
    renamed: bool,
}

impl Drop for Temp {
    fn drop(&mut self) {
        if !self.renamed {
            let _ = fs::remove_file(&self.path);
        }
    }
}

fn write_temp(
    target: &Path,
    bytes: &[u8],
    next: &mut dyn FnMut() -> u64,
) -> Result<Temp, OutputError> {
    for _ in 0..TEMP_ATTEMPTS {
        let path = temp_path(target, next());
        let mut file: File = match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(source) => {
                return Err(OutputError::CreateTemp {
                    path: target.to_path_buf(),
                    source,
                })
            }
        };
        let temp = Temp {
            path,
            renamed: false,
        };
        return match file.write_all(bytes).and_then(|()| file.sync_all()) {
            Ok(()) => Ok(temp),
            Err(source) => Err(OutputError::Write {
                path: target.to_path_buf(),
                temp: temp.path.clone(),
                source,
            }),
        };
    }
    Err(OutputError::CreateTemp {
        path: target.to_path_buf(),
        source: io::Error::new(
            io::ErrorKind::AlreadyExists,
            format!("{TEMP_ATTEMPTS} temporary names were all taken"),
        ),
    })
}

/// [`write_files`] after the targets were checked; `next` gives temporary-name counters.
fn write_checked(
    files: &[(&Path, &[u8])],
    next: &mut dyn FnMut() -> u64,
) -> Result<(), OutputError> {
    let mut temps = Vec::with_capacity(files.len());
    for (path, bytes) in files {
        temps.push(write_temp(path, bytes, next)?);
    }
    // on an early return the remaining temporaries are dropped, which removes them
    for ((path, _), mut temp) in files.iter().zip(temps) {
        if let Err(source) = fs::rename(&temp.path, path) {
            return Err(OutputError::Rename {
                path: path.to_path_buf(),
                temp: temp.path.clone(),
                source,
            });
        }
        temp.renamed = true;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
