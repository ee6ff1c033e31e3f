//! Wavefront OBJ: positions (`v x y z`) and triangles (`f a b c`).
//!
//! Face corners may be `a`, `a/b`, `a/b/c` or `a//c`; only the position index is used.
//! Indices are 1-based; negative indices count back from the last vertex defined so far.
//! `vt`, `vn`, `vp`, `o`, `g`, `s`, `usemtl`, `mtllib`, `l`, `p` and comments are ignored.
//! Faces with other than three corners are an error (no silent triangulation).

use super::{coordinate_problem, open_regular, write_file, InputError, InputErrorKind, Limits};
use std::fmt::Write as _;
use std::io::{BufRead, Read};
use std::path::Path;

/// Positions and triangles of one OBJ file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObjMesh {
    pub positions: Vec<[f32; 3]>,
    /// 0-based indices.
    pub triangles: Vec<[u32; 3]>,
}

/// Read an OBJ file from disk: a regular file of at most
/// [`MAX_OBJ_BYTES`](super::MAX_OBJ_BYTES), read line by line.
pub fn read_obj(path: &Path) -> Result<ObjMesh, InputError> {
    read_obj_with(path, &Limits::default())
}

/// [`read_obj`] under the given limits.
pub fn read_obj_with(path: &Path, limits: &Limits) -> Result<ObjMesh, InputError> {
    let (mut r, _) = open_regular(path, limits.max_obj_bytes, "an OBJ file")?;
    parse_obj_from(path, &mut r, limits)
}

/// Parse OBJ text; `path` only names the source in error messages.
pub fn parse_obj(path: &Path, bytes: &[u8]) -> Result<ObjMesh, InputError> {
    parse_obj_from(path, &mut &bytes[..], &Limits::default())
}

/// Parse OBJ text line by line under `limits` (line length, vertex and triangle counts).
fn parse_obj_from(
    path: &Path,
    r: &mut impl BufRead,
    limits: &Limits,
) -> Result<ObjMesh, InputError> {
    let max_line = limits.max_line_bytes;
    let mut mesh = ObjMesh::default();
    // Line of every face whose indices could not be checked yet (forward references).
    let mut pending: Vec<(usize, usize)> = Vec::new();
    let mut raw = Vec::new();
    for line_no in 1.. {
        raw.clear();
        let got = r
            .by_ref()
            .take(max_line.saturating_add(1))
            .read_until(b'\n', &mut raw)
            .map_err(|e| {
                InputError::new(
                    InputErrorKind::Io,
                    path,
                    format!("cannot read line {line_no}: {e}"),
                )
            })?;
        if got == 0 {
            break;
        }
        if raw.len() as u64 > max_line {
            return Err(InputError::new(
                InputErrorKind::Limit,
                path,
                format!("line {line_no}: longer than the limit of {max_line} bytes"),
            ));
        }
        let text = String::from_utf8_lossy(&raw);
        let line = text.split('#').next().unwrap_or("");
        parse_line(path, line_no, line, limits, &mut mesh, &mut pending)?;
    }
    let n = mesh.positions.len();
    for &(t, line_no) in &pending {
        if let Some(&bad) = mesh.triangles[t].iter().find(|&&i| i as usize >= n) {
            return Err(InputError::at(
                path,
                format!(
                    "line {line_no}: face index {} out of range: the file has {n} vertices",
                    bad as u64 + 1
                ),
            ));
        }
    }
    Ok(mesh)
}

/// One line without its comment: `v` and `f` update `mesh`, everything else is ignored.
fn parse_line(
    path: &Path,
    line_no: usize,
    line: &str,
    limits: &Limits,
    mesh: &mut ObjMesh,
    pending: &mut Vec<(usize, usize)>,
) -> Result<(), InputError> {
    let err = |msg: String| InputError::at(path, format!("line {line_no}: {msg}"));
    let limit = |msg: String| {
        InputError::new(
            InputErrorKind::Limit,
            path,
            format!("line {line_no}: {msg}"),
        )
    };
    let mut tokens = line.split_ascii_whitespace();
    match tokens.next() {
        Some("v") => {
            let vertex = mesh.positions.len() + 1;
            if vertex as u64 * 3 > limits.max_coordinates {
                return Err(limit(format!(
                    "vertex {vertex} is beyond the limit of {} coordinates",
                    limits.max_coordinates
                )));
            }
            let mut p = [0f32; 3];
            for (k, c) in p.iter_mut().enumerate() {
                let t = tokens
                    .next()
                    .ok_or_else(|| err(format!("vertex has {k} coordinates, expected 3")))?;
                let x: f32 = t
                    .parse()
                    .map_err(|_| err(format!("bad vertex coordinate {t:?}")))?;
                if let Some(why) = coordinate_problem(x) {
                    return Err(InputError::new(
                        InputErrorKind::Coordinate,
                        path,
                        format!("line {line_no}: {why} {t:?} in vertex {vertex}"),
                    ));
                }
                *c = x;
            }
            mesh.positions.push(p);
        }
        Some("f") => {
            if mesh.triangles.len() as u64 >= limits.max_triangles {
                return Err(limit(format!(
                    "more than the limit of {} triangles",
                    limits.max_triangles
                )));
            }
            let corners: Vec<&str> = tokens.collect();
            if corners.len() != 3 {
                return Err(err(format!(
                    "face has {} vertices; only triangles are supported (triangulate the mesh before export)",
                    corners.len()
                )));
            }
            let n = mesh.positions.len() as i64;
            let mut tri = [0u32; 3];
            let mut forward = false;
            for (k, c) in corners.iter().enumerate() {
                let idx_str = c.split('/').next().unwrap_or("");
                let idx: i64 = idx_str
                    .parse()
                    .map_err(|_| err(format!("bad face index {c:?}")))?;
                let zero_based = if idx > 0 {
                    forward |= idx > n;
                    idx - 1
                } else if idx < 0 {
                    let z = n + idx;
                    if z < 0 {
                        return Err(err(format!(
                            "face index {idx} out of range: only {n} vertices defined before this line"
                        )));
                    }
                    z
                } else {
                    return Err(err(
                        "face index 0 is invalid (OBJ indices start at 1)".into()
                    ));
                };
                if zero_based > u32::MAX as i64 {
                    return Err(err(format!("face index {idx} out of range")));
                }
                tri[k] = zero_based as u32;
            }
            if forward {
                pending.push((mesh.triangles.len(), line_no));
            }
            mesh.triangles.push(tri);
        }
        _ => {}
    }
    Ok(())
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
    fn crlf_comments_and_last_line_without_break() {
        let src = b"v 0 0 0\r\nv 1 0 0 # x\r\nv 1 1 0\r\n\r\nf 1 2 3";
        let m = parse_obj(Path::new("t.obj"), src).unwrap();
        assert_eq!(
            m.positions,
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]
        );
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        let e = parse_obj(Path::new("t.obj"), b"v 0 0 0\r\n\xff\r\nv 1 x 0\r\n").unwrap_err();
        assert!(e.to_string().contains("line 3"), "{e}");
    }

    #[test]
    fn round_trip_text() {
        let pos = vec![
            [0.1f32, -2.5e-7, 3.0],
            [1.0, 2.0, 3.0],
            [1e15, f32::MIN_POSITIVE, -1e15],
        ];
        let tris = vec![[0u32, 1, 2]];
        let t = obj_text(&pos, &tris);
        let m = parse_obj(Path::new("t.obj"), t.as_bytes()).unwrap();
        assert_eq!(m.positions, pos);
        assert_eq!(m.triangles, tris);
    }
}
