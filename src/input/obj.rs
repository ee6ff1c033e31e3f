//! Wavefront OBJ: positions (`v x y z`) and triangles (`f a b c`).
//!
//! Face corners may be `a`, `a/b`, `a/b/c` or `a//c`; only the position index is used.
//! Indices are 1-based; negative indices count back from the last vertex defined so far.
//! `vt`, `vn`, `vp`, `o`, `g`, `s`, `usemtl`, `mtllib`, `l`, `p` and comments are ignored.
//! Faces with other than three corners are an error (no silent triangulation).

use super::{read_file, write_file, InputError};
use std::fmt::Write as _;
use std::path::Path;

/// Positions and triangles of one OBJ file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObjMesh {
    pub positions: Vec<[f32; 3]>,
    /// 0-based indices.
    pub triangles: Vec<[u32; 3]>,
}

/// Read an OBJ file from disk.
pub fn read_obj(path: &Path) -> Result<ObjMesh, InputError> {
    let bytes = read_file(path)?;
    parse_obj(path, &bytes)
}

/// Parse OBJ text; `path` only names the source in error messages.
pub fn parse_obj(path: &Path, bytes: &[u8]) -> Result<ObjMesh, InputError> {
    let text = String::from_utf8_lossy(bytes);
    let mut positions: Vec<[f32; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    // Line of every face whose indices could not be checked yet (forward references).
    let mut pending: Vec<(usize, usize)> = Vec::new();
    let err = |line: usize, msg: String| InputError::at(path, format!("line {line}: {msg}"));

    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("");
        let mut tokens = line.split_ascii_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        match keyword {
            "v" => {
                let mut p = [0f32; 3];
                for (k, c) in p.iter_mut().enumerate() {
                    let t = tokens.next().ok_or_else(|| {
                        err(line_no, format!("vertex has {k} coordinates, expected 3"))
                    })?;
                    let x: f32 = t
                        .parse()
                        .map_err(|_| err(line_no, format!("bad vertex coordinate {t:?}")))?;
                    if !x.is_finite() {
                        return Err(err(
                            line_no,
                            format!(
                                "non-finite vertex coordinate {t:?} (NaN or Inf) in vertex {}",
                                positions.len() + 1
                            ),
                        ));
                    }
                    *c = x;
                }
                positions.push(p);
            }
            "f" => {
                let corners: Vec<&str> = tokens.collect();
                if corners.len() != 3 {
                    return Err(err(
                        line_no,
                        format!(
                            "face has {} vertices; only triangles are supported (triangulate the mesh before export)",
                            corners.len()
                        ),
                    ));
                }
                let mut tri = [0u32; 3];
                let mut forward = false;
                for (k, c) in corners.iter().enumerate() {
                    let idx_str = c.split('/').next().unwrap_or("");
                    let idx: i64 = idx_str
                        .parse()
                        .map_err(|_| err(line_no, format!("bad face index {c:?}")))?;
                    let n = positions.len() as i64;
                    let zero_based = if idx > 0 {
                        if idx > n {
                            forward = true;
                        }
                        idx - 1
                    } else if idx < 0 {
                        let z = n + idx;
                        if z < 0 {
                            return Err(err(
                                line_no,
                                format!(
                                    "face index {idx} out of range: only {n} vertices defined before this line"
                                ),
                            ));
                        }
                        z
                    } else {
                        return Err(err(
                            line_no,
                            "face index 0 is invalid (OBJ indices start at 1)".into(),
                        ));
                    };
                    if zero_based > u32::MAX as i64 {
                        return Err(err(line_no, format!("face index {idx} out of range")));
                    }
                    tri[k] = zero_based as u32;
                }
                if forward {
                    pending.push((triangles.len(), line_no));
                }
                triangles.push(tri);
            }
            _ => {}
        }
    }
    let n = positions.len();
    for &(t, line_no) in &pending {
        if let Some(&bad) = triangles[t].iter().find(|&&i| i as usize >= n) {
            return Err(err(
                line_no,
                format!(
                    "face index {} out of range: the file has {n} vertices",
                    bad as u64 + 1
                ),
            ));
        }
    }
    Ok(ObjMesh {
        positions,
        triangles,
    })
}

/// OBJ text of positions and triangles (`v` and `f` lines, 1-based). Coordinates are
/// written in shortest round-trip form, so reading them back gives the same f32 values.
pub fn obj_text(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> String {
    let mut s = String::with_capacity(positions.len() * 32 + triangles.len() * 16);
    for p in positions {
        let _ = writeln!(s, "v {} {} {}", p[0], p[1], p[2]);
    }
    for t in triangles {
        let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    s
}

/// Write positions and triangles as an OBJ file.
pub fn write_obj(
    path: &Path,
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
) -> Result<(), InputError> {
    write_file(path, obj_text(positions, triangles).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_forms_and_negative_indices() {
        let src = b"# c\nmtllib a.mtl\no x\nv 0 0 0\nv 1 0 0\nvt 0 0\nvn 0 0 1\nv 0 1 0\ng g\ns 1\nusemtl m\nf 1/1/1 2/1/1 3/1/1\nf 1//1 2//1 3//1\nf -3 -2 -1\nf 1/2 2/2 3/2\n";
        let m = parse_obj(Path::new("t.obj"), src).unwrap();
        assert_eq!(m.positions.len(), 3);
        assert_eq!(m.triangles, vec![[0, 1, 2]; 4]);
    }

    #[test]
    fn round_trip_text() {
        let pos = vec![
            [0.1f32, -2.5e-7, 3.0],
            [1.0, 2.0, 3.0],
            [f32::MAX, f32::MIN_POSITIVE, 0.0],
        ];
        let tris = vec![[0u32, 1, 2]];
        let t = obj_text(&pos, &tris);
        let m = parse_obj(Path::new("t.obj"), t.as_bytes()).unwrap();
        assert_eq!(m.positions, pos);
        assert_eq!(m.triangles, tris);
    }
}
