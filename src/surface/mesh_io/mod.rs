//! Mesh files: Wavefront OBJ (through tobj) and glTF 2.0 `.gltf`/`.glb` (through the gltf
//! crate), read into one [`RawMesh`]: positions, optional normals and UVs, triangles.

mod gltf_file;

use std::path::Path;

use glam::{Vec2, Vec3};

use crate::error::{Error, Result};
use gltf_file::read_gltf;

/// Largest mesh accepted, in triangles.
pub const MAX_TRIANGLES: usize = 50_000_000;

/// A mesh as read from a file, before normals, UVs and tangents are completed.
#[derive(Clone, Debug, Default)]
pub struct RawMesh {
    /// Positions, metres (node transforms applied).
    pub positions: Vec<Vec3>,
    /// Per-vertex normals, when the file has them for every vertex.
    pub normals: Option<Vec<Vec3>>,
    /// Per-vertex UVs (glTF convention, v down the image), when the file has them.
    pub uvs: Option<Vec<Vec2>>,
    /// Triangles (indices into the vertex arrays).
    pub triangles: Vec<[u32; 3]>,
}

/// Largest vertex coordinate accepted (its square and products stay finite in f32).
pub const MAX_COORDINATE: f32 = 1e18;

/// Smallest extent (the bounding box's longest side) a mesh may have: products of its
/// edges stay normal f32 numbers.
pub const MIN_EXTENT: f32 = 1e-18;

impl RawMesh {
    /// Checks indices and values; names `path` in the error.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let n = self.positions.len();
        if self.triangles.is_empty() {
            return Err(Error::input(path, "the mesh has no triangles"));
        }
        if self.triangles.len() > MAX_TRIANGLES {
            return Err(Error::input(
                path,
                format!(
                    "{} triangles is more than the limit of {MAX_TRIANGLES}",
                    self.triangles.len()
                ),
            ));
        }
        if let Some((k, t)) = self
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&i| i as usize >= n))
        {
            return Err(Error::input(
                path,
                format!(
                    "triangle {k} uses vertex {} but the mesh has {n} vertices",
                    t.iter().max().unwrap()
                ),
            ));
        }
        if let Some(k) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::input(
                path,
                format!("vertex {k} has a non-finite position {}", self.positions[k]),
            ));
        }
        // squared lengths and cross products of f32 coordinates past 1e18 overflow, and a
        // mesh whose used vertices all sit at one point has no surface to drape
        if let Some(k) = self
            .positions
            .iter()
            .position(|p| p.abs().max_element() > MAX_COORDINATE)
        {
            return Err(Error::input(
                path,
                format!(
                    "vertex {k} at {} lies beyond {MAX_COORDINATE:e} (in any unit): rescale the mesh",
                    self.positions[k]
                ),
            ));
        }
        let (lo, hi) = self
            .triangles
            .iter()
            .flatten()
            .map(|&i| self.positions[i as usize])
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p), hi.max(p))
            });
        let size = (hi - lo).max_element();
        if size.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err(Error::input(
                path,
                format!("every vertex the triangles use is at one point, {lo}"),
            ));
        }
        if size < MIN_EXTENT {
            return Err(Error::input(
                path,
                format!("the mesh spans only {size:e} (in any unit; at least {MIN_EXTENT:e} is needed for f32 areas): rescale it"),
            ));
        }
        for (what, len) in [
            ("normals", self.normals.as_ref().map(Vec::len)),
            ("texture coordinates", self.uvs.as_ref().map(Vec::len)),
        ] {
            if let Some(l) = len {
                if l != n {
                    return Err(Error::input(path, format!("{l} {what} for {n} vertices")));
                }
            }
        }
        if let Some(uvs) = &self.uvs {
            if let Some(k) = uvs.iter().position(|u| !u.is_finite()) {
                return Err(Error::input(
                    path,
                    format!("vertex {k} has non-finite texture coordinates"),
                ));
            }
        }
        Ok(())
    }
}

/// Reads an OBJ or glTF mesh, chosen by extension (`.obj`, `.gltf`, `.glb`) or magic.
pub fn read_mesh(path: &Path) -> Result<RawMesh> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if bytes.is_empty() {
        return Err(Error::input(path, "file is empty"));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let mesh = if bytes.starts_with(b"glTF") || ext == "glb" || ext == "gltf" {
        // every accessor is checked before the gltf crate reads it; should the crate still
        // panic on something unchecked, the file is named as the cause
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read_gltf(path, &bytes))).map_err(|p| {
            let why = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Error::input(path, format!("the glTF reader failed on this file ({why})"))
        })??
    } else if ext == "obj" {
        read_obj(path, &bytes)?
    } else {
        return Err(Error::input(path, "unknown mesh format (expected .obj, .gltf or .glb)"));
    };
    mesh.validate(path)?;
    Ok(mesh)
}

/// OBJ through tobj: every object and group, faces triangulated, one index per vertex.
/// Normals and UVs are kept only when every vertex has them.
fn read_obj(path: &Path, bytes: &[u8]) -> Result<RawMesh> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    check_obj_indices(bytes).map_err(|e| Error::input(path, format!("invalid OBJ: {e}")))?;
    let mut reader = std::io::BufReader::new(bytes);
    // Materials are not used: never open .mtl files.
    let (models, _) = tobj::load_obj_buf(&mut reader, &opts, |_| Err(tobj::LoadError::OpenFileFailed))
        .map_err(|e| Error::input(path, format!("invalid OBJ: {e}")))?;
    let mut mesh = RawMesh::default();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    let (mut all_normals, mut all_uvs) = (true, true);
    for m in &models {
        let msh = &m.mesh;
        let base = mesh.positions.len() as u32;
        let nv = msh.positions.len() / 3;
        mesh.positions
            .extend(msh.positions.chunks_exact(3).map(|p| Vec3::new(p[0], p[1], p[2])));
        if msh.normals.len() == nv * 3 {
            normals.extend(msh.normals.chunks_exact(3).map(|n| Vec3::new(n[0], n[1], n[2])));
        } else {
            all_normals = false;
        }
        if msh.texcoords.len() == nv * 2 {
            // OBJ's v grows up the image; glTF's (drape's) grows down.
            uvs.extend(msh.texcoords.chunks_exact(2).map(|t| Vec2::new(t[0], 1.0 - t[1])));
        } else {
            all_uvs = false;
        }
        if !msh.indices.len().is_multiple_of(3) {
            return Err(Error::input(
                path,
                format!("object {:?}: faces did not triangulate", m.name),
            ));
        }
        for t in msh.indices.chunks_exact(3) {
            mesh.triangles.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    if mesh.positions.is_empty() {
        return Err(Error::input(path, "OBJ has no vertices"));
    }
    mesh.normals = all_normals.then_some(normals);
    mesh.uvs = all_uvs.then_some(uvs);
    Ok(mesh)
}

/// The face indices of an OBJ checked as tobj will resolve them, before it does: 0 is no
/// index, a relative (negative) index may not reach before the first element read so
/// far, and none may be past 2^31 (tobj multiplies indices by 3 unchecked: fuzzing found
/// a relative texture index that overflowed there). `Err` names the line.
fn check_obj_indices(bytes: &[u8]) -> std::result::Result<(), String> {
    let text = String::from_utf8_lossy(bytes);
    let mut counts = [0usize; 3];
    for (line_no, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => counts[0] += 1,
            Some("vt") => counts[1] += 1,
            Some("vn") => counts[2] += 1,
            Some("f") | Some("l") | Some("p") => {
                for corner in words {
                    for (k, part) in corner.split('/').enumerate().take(3) {
                        let Ok(i) = part.parse::<i64>() else { continue };
                        let what = ["vertex", "texture coordinate", "normal"][k];
                        let fine = match i {
                            0 => false,
                            i if i < 0 => i.unsigned_abs() as usize <= counts[k],
                            i => i <= 1 << 31,
                        };
                        if !fine {
                            return Err(format!(
                                "line {}: {what} index {i} refers to no {what} ({} read so far; OBJ indices start at 1, negative ones count back)",
                                line_no + 1,
                                counts[k]
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}
