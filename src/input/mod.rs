//! Readers for point-cache inputs: OBJ reference mesh + PC2 / MDD cache, or a numbered OBJ
//! sequence. OWNER: input helper.

use std::path::Path;

/// A deforming triangle mesh with fixed connectivity, positions in the source's units.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// Short name (file stem), used to name the clip.
    pub name: String,
    /// 0-based vertex indices, counter-clockwise as in the source.
    pub triangles: Vec<[u32; 3]>,
    /// frames[f][v]: position of vertex v in frame f. Every frame has the same vertex count.
    pub frames: Vec<Vec<[f32; 3]>>,
    /// Frames per second when the source states it (PC2 sample rate), else None.
    pub fps: Option<f32>,
}

/// Any input problem, with the file and position it concerns.
#[derive(Debug)]
pub struct InputError(pub String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for InputError {}

/// Load a sequence: `input` is a .pc2 or .mdd file (then `mesh` is required) or an OBJ pattern
/// with a printf-style `%04d` (then `mesh` is optional: the first frame gives connectivity).
pub fn load(mesh: Option<&Path>, input: &str) -> Result<Sequence, InputError> {
    let _ = (mesh, input);
    unimplemented!("input helper")
}
