//! The vertex map of a welded stream: glTF vertices to codec vertices and back.

use super::accessor::accessor_view;
use super::{read_base_mesh, StreamDesc};
use crate::DecodeError;
use serde_json::Value;

/// The map from glTF vertices to codec vertices of a stream with a `vertexMap`: glTF vertex `v`
/// shows codec vertex `indices()[v]`. Validated on construction: every entry is below
/// `codec_count` and every codec vertex is mapped from at least one glTF vertex.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VertexMap {
    indices: Vec<u32>,
    codec_count: usize,
}

impl VertexMap {
    /// Check and wrap a map (`indices[v]` = codec vertex of glTF vertex `v`).
    pub fn new(indices: Vec<u32>, codec_count: usize) -> Result<VertexMap, DecodeError> {
        if codec_count == 0 || codec_count > indices.len() {
            return Err(DecodeError::BadValue {
                what: "vertexMap",
                detail: format!(
                    "{codec_count} codec vertices for {} glTF vertices",
                    indices.len()
                ),
            });
        }
        let mut seen = vec![false; codec_count];
        for (v, &c) in indices.iter().enumerate() {
            match seen.get_mut(c as usize) {
                Some(s) => *s = true,
                None => {
                    return Err(DecodeError::BadValue {
                        what: "vertexMap",
                        detail: format!(
                            "glTF vertex {v} maps to codec vertex {c}, vertexCount is {codec_count}"
                        ),
                    })
                }
            }
        }
        if let Some(c) = seen.iter().position(|s| !s) {
            return Err(DecodeError::BadValue {
                what: "vertexMap",
                detail: format!("codec vertex {c} is mapped from no glTF vertex"),
            });
        }
        Ok(VertexMap {
            indices,
            codec_count,
        })
    }

    /// `indices()[v]`: the codec vertex glTF vertex `v` shows.
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    /// Number of glTF vertices (the primitive's POSITION count).
    pub fn gltf_count(&self) -> usize {
        self.indices.len()
    }

    /// Number of codec vertices (the stream's `vertexCount`).
    pub fn codec_count(&self) -> usize {
        self.codec_count
    }

    /// The lowest glTF vertex mapped to each codec vertex (whose POSITION is the codec base).
    pub fn representatives(&self) -> Vec<u32> {
        let mut rep = vec![u32::MAX; self.codec_count];
        for (v, &c) in self.indices.iter().enumerate() {
            let r = &mut rep[c as usize];
            if *r == u32::MAX {
                *r = v as u32;
            }
        }
        rep
    }

    /// Triangles of glTF vertices re-indexed to codec vertices. Indices not below the glTF
    /// vertex count are an error.
    pub fn codec_triangles(&self, triangles: &[[u32; 3]]) -> Result<Vec<[u32; 3]>, DecodeError> {
        let n = self.indices.len();
        triangles
            .iter()
            .enumerate()
            .map(|(j, t)| {
                let mut out = [0u32; 3];
                for k in 0..3 {
                    out[k] =
                        *self
                            .indices
                            .get(t[k] as usize)
                            .ok_or_else(|| DecodeError::BadValue {
                                what: "vertex index",
                                detail: format!("triangle {j} uses vertex {} of {n}", t[k]),
                            })?;
                }
                Ok(out)
            })
            .collect()
    }

    /// Codec-vertex positions (one decoded frame) in glTF-vertex order.
    pub fn expand(&self, codec: &[[f32; 3]]) -> Result<Vec<[f32; 3]>, DecodeError> {
        let mut out = vec![[0f32; 3]; self.indices.len()];
        self.expand_into(codec, &mut out)?;
        Ok(out)
    }

    /// [`expand`](Self::expand) into a caller buffer of `gltf_count()` entries (no allocation:
    /// for per-frame playback).
    pub fn expand_into(&self, codec: &[[f32; 3]], out: &mut [[f32; 3]]) -> Result<(), DecodeError> {
        expand_positions(codec, &self.indices, out)
    }
}

/// Expand codec-vertex positions to glTF-vertex order: `out[v] = codec[map[v]]`. `out` must
/// have `map.len()` entries and every `map[v]` must be below `codec.len()` (errors otherwise;
/// a [`VertexMap`] guarantees it). The same works for any per-vertex triple (e.g. normals).
pub fn expand_positions(
    codec: &[[f32; 3]],
    map: &[u32],
    out: &mut [[f32; 3]],
) -> Result<(), DecodeError> {
    if out.len() != map.len() {
        return Err(DecodeError::BadCount {
            what: "expanded vertex buffer length",
            value: out.len() as u64,
            limit: map.len() as u64,
        });
    }
    for (v, (o, &c)) in out.iter_mut().zip(map).enumerate() {
        *o = *codec.get(c as usize).ok_or_else(|| DecodeError::BadValue {
            what: "vertexMap",
            detail: format!(
                "glTF vertex {v} maps to codec vertex {c}, the frame has {}",
                codec.len()
            ),
        })?;
    }
    Ok(())
}

/// Read and validate a stream's `vertexMap` (None when the stream has none). The accessor's
/// values must all be below `vertexCount`, and every codec vertex must be mapped.
pub fn read_vertex_map(
    json: &Value,
    buffers: &[&[u8]],
    stream: &StreamDesc,
) -> Result<Option<VertexMap>, DecodeError> {
    let Some(a) = stream.vertex_map else {
        return Ok(None);
    };
    let (view, ct) = accessor_view(json, buffers, a, "SCALAR", &[5123, 5125])?;
    if view.count != stream.gltf_vertex_count {
        return Err(DecodeError::BadValue {
            what: "vertexMap",
            detail: format!(
                "accessor {a} has {} entries, the primitive has {} vertices",
                view.count, stream.gltf_vertex_count
            ),
        });
    }
    let mut indices = Vec::with_capacity(view.count);
    for k in 0..view.count {
        let o = k * view.stride;
        let value = if ct == 5123 {
            view.data
                .get(o..o + 2)
                .map(|b| u16::from_le_bytes([b[0], b[1]]) as u32)
        } else {
            view.data
                .get(o..o + 4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        }
        .ok_or(DecodeError::Truncated {
            what: "vertexMap element",
            offset: o,
        })?;
        indices.push(value);
    }
    VertexMap::new(indices, stream.vertex_count).map(Some)
}

/// The meshes of one stream: the codec base mesh the stream is coded on, and the glTF
/// primitive's triangles for output (normals, rendering).
#[derive(Debug, Clone, PartialEq)]
pub struct StreamMesh {
    /// Codec base positions (frame 0 of the stream): POSITION, or with a vertex map POSITION of
    /// the lowest glTF vertex mapped to each codec vertex.
    pub positions: Vec<[f32; 3]>,
    /// Codec triangles: the primitive's triangles through the vertex map (all of them, in order).
    pub triangles: Vec<[u32; 3]>,
    /// The primitive's own triangles (glTF vertex indices).
    pub gltf_triangles: Vec<[u32; 3]>,
    /// The stream's vertex map, if it has one.
    pub vertex_map: Option<VertexMap>,
}

impl StreamMesh {
    /// Number of glTF vertices (the primitive's POSITION count).
    pub fn gltf_vertex_count(&self) -> usize {
        self.vertex_map
            .as_ref()
            .map_or(self.positions.len(), VertexMap::gltf_count)
    }

    /// A decoded frame (codec vertices) in glTF-vertex order (a copy when there is no map).
    pub fn expand(&self, codec: &[[f32; 3]]) -> Result<Vec<[f32; 3]>, DecodeError> {
        match &self.vertex_map {
            Some(m) => m.expand(codec),
            None if codec.len() == self.positions.len() => Ok(codec.to_vec()),
            None => Err(DecodeError::BadCount {
                what: "frame vertex count",
                value: codec.len() as u64,
                limit: self.positions.len() as u64,
            }),
        }
    }
}

/// Read the meshes of `stream` (see [`StreamMesh`]): the primitive's base mesh
/// ([`read_base_mesh`]) and, with a `vertexMap`, the derived codec mesh.
pub fn read_stream_mesh(
    json: &Value,
    buffers: &[&[u8]],
    stream: &StreamDesc,
) -> Result<StreamMesh, DecodeError> {
    let (positions, gltf_triangles) = read_base_mesh(json, buffers, stream.mesh, stream.primitive)?;
    match read_vertex_map(json, buffers, stream)? {
        None => Ok(StreamMesh {
            positions,
            triangles: gltf_triangles.clone(),
            gltf_triangles,
            vertex_map: None,
        }),
        Some(map) => {
            if map.gltf_count() != positions.len() {
                return Err(DecodeError::BadValue {
                    what: "vertexMap",
                    detail: format!(
                        "{} entries for {} POSITION elements",
                        map.gltf_count(),
                        positions.len()
                    ),
                });
            }
            let codec_positions = map
                .representatives()
                .iter()
                .map(|&v| positions[v as usize])
                .collect();
            let triangles = map.codec_triangles(&gltf_triangles)?;
            Ok(StreamMesh {
                positions: codec_positions,
                triangles,
                gltf_triangles,
                vertex_map: Some(map),
            })
        }
    }
}
