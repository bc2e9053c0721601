//! Mesh files: Wavefront OBJ (through tobj) and glTF 2.0 `.gltf`/`.glb` (through the gltf
//! crate), read into one [`RawMesh`]: positions, optional normals and UVs, triangles.

use std::path::{Component, Path};

use glam::{Mat3, Mat4, Vec2, Vec3};
use gltf::mesh::Mode;

use crate::error::{Error, Result};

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

/// True for a relative URI that stays inside the glTF's folder.
fn safe_relative_uri(uri: &str) -> bool {
    if uri.contains("://") || uri.starts_with('/') || uri.starts_with('\\') || uri.contains(':') {
        return false;
    }
    let decoded = urlencoding::decode(uri)
        .map(|c| c.into_owned())
        .unwrap_or_else(|_| uri.to_string());
    Path::new(&decoded)
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// Reads float vectors of `N` components from an accessor of any component type allowed
/// by glTF and KHR_mesh_quantization (normalized integers are mapped to -1..1 / 0..1).
fn read_floats<const N: usize>(accessor: gltf::Accessor, buffers: &[gltf::buffer::Data]) -> Option<Vec<[f32; N]>>
where
    [f32; N]: gltf::accessor::Item,
    [i8; N]: gltf::accessor::Item,
    [u8; N]: gltf::accessor::Item,
    [i16; N]: gltf::accessor::Item,
    [u16; N]: gltf::accessor::Item,
{
    use gltf::accessor::{DataType, Iter};
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d.0[..]);
    let norm = accessor.normalized();
    macro_rules! ints {
        ($t:ty, $scale:expr, $min:expr) => {
            Iter::<[$t; N]>::new(accessor.clone(), get)?
                .map(|v| {
                    v.map(|x| {
                        if norm {
                            (x as f32 / $scale).max($min)
                        } else {
                            x as f32
                        }
                    })
                })
                .collect()
        };
    }
    Some(match accessor.data_type() {
        DataType::F32 => Iter::<[f32; N]>::new(accessor.clone(), get)?.collect(),
        DataType::I8 => ints!(i8, 127.0, -1.0),
        DataType::U8 => ints!(u8, 255.0, 0.0),
        DataType::I16 => ints!(i16, 32767.0, -1.0),
        DataType::U16 => ints!(u16, 65535.0, 0.0),
        DataType::U32 => return None,
    })
}

/// Bytes a vertex costs once loaded and prepared (positions, normals, UVs, tangents,
/// BVH share), for refusing an accessor whose count would not fit the memory budget.
const BYTES_PER_LOADED_VERTEX: u64 = 64;

/// Checks an accessor before the gltf crate reads it: its elements are `want` (the
/// crate reads items of the size asked for, whatever the accessor says: fuzzing found a
/// VEC2 POSITION), it has at least one (the crate computes `count - 1` unchecked), its
/// count fits the memory budget (a sparse accessor declares any count without bytes
/// behind it), and its elements lie inside its buffer view and the view inside its
/// buffer, with a stride no smaller than an element (the crate asserts that, and would
/// panic).
fn check_accessor(
    acc: &gltf::Accessor,
    want: gltf::accessor::Dimensions,
    buffers: &[gltf::buffer::Data],
    budget: u64,
) -> std::result::Result<(), String> {
    if acc.dimensions() != want {
        return Err(format!(
            "accessor {} holds {:?} elements; glTF requires {want:?}",
            acc.index(),
            acc.dimensions()
        ));
    }
    let (count, elem) = (acc.count() as u64, acc.size() as u64);
    if count == 0 {
        return Err(format!(
            "accessor {} has count 0 (glTF requires at least 1)",
            acc.index()
        ));
    }
    let need = count.saturating_mul(BYTES_PER_LOADED_VERTEX);
    if need > budget {
        return Err(format!(
            "accessor {} declares {count} elements, about {:.1} GB once loaded, more than the memory budget ({:.1} GB)",
            acc.index(),
            crate::budget::gb(need),
            crate::budget::gb(budget)
        ));
    }
    if let Some(sparse) = acc.sparse() {
        if sparse.count() as u64 > count {
            return Err(format!(
                "accessor {}: its sparse count {} exceeds its count {count}",
                acc.index(),
                sparse.count()
            ));
        }
    }
    let Some(view) = acc.view() else { return Ok(()) };
    let stride = view.stride().map_or(elem, |s| s as u64);
    if stride < elem {
        return Err(format!(
            "accessor {}: buffer view {} has byteStride {stride}, smaller than its {elem}-byte elements",
            acc.index(),
            view.index()
        ));
    }
    let end = (acc.offset() as u64)
        .saturating_add((count - 1).saturating_mul(stride))
        .saturating_add(elem);
    if end > view.length() as u64 {
        return Err(format!(
            "accessor {} reaches byte {end} of buffer view {}, which has {} bytes",
            acc.index(),
            view.index(),
            view.length()
        ));
    }
    let have = buffers.get(view.buffer().index()).map_or(0, |b| b.0.len() as u64);
    if (view.offset() as u64).saturating_add(view.length() as u64) > have {
        return Err(format!(
            "buffer view {} ends at byte {}, past the {have} bytes of buffer {}",
            view.index(),
            view.offset() + view.length(),
            view.buffer().index()
        ));
    }
    Ok(())
}

/// The nodes a walk starts from when a glTF has no scene: those no node lists as a
/// child (one pass). Refused when a node is listed as a child twice (glTF node graphs
/// are trees) or when nodes lie on a cycle (they have a parent, yet no root reaches them).
fn root_nodes(doc: &gltf::Document) -> std::result::Result<Vec<usize>, String> {
    let n = doc.nodes().len();
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for node in doc.nodes() {
        for c in node.children() {
            if let Some(p) = parent[c.index()].replace(node.index()) {
                return Err(format!(
                    "node {} is a child of both node {p} and node {} (a glTF node graph is a tree)",
                    c.index(),
                    node.index()
                ));
            }
        }
    }
    // every node with a parent must lead up to a root; with one parent each, a node
    // whose chain of parents comes back to itself lies on a cycle
    let mut settled = vec![false; n];
    for start in 0..n {
        let (mut at, mut steps) = (start, 0usize);
        while let Some(p) = parent[at] {
            if settled[at] {
                break;
            }
            steps += 1;
            if p == start || steps > n {
                return Err(format!("node {start} is its own ancestor (the node graph has a cycle)"));
            }
            at = p;
        }
        // everything on this chain leads to a root
        let mut at = start;
        while !settled[at] {
            settled[at] = true;
            match parent[at] {
                Some(p) => at = p,
                None => break,
            }
        }
    }
    Ok((0..n).filter(|&i| parent[i].is_none()).collect())
}

/// glTF 2.0 (`.gltf` with external or data-URI buffers, or `.glb`): every mesh primitive
/// of the default scene (else of every node), node transforms applied.
/// Refuses a primitive whose attributes, indices or morph targets name an accessor the
/// file does not have, before the crate's validation reads `accessors[i]` for them (it
/// indexes without a check, and panics; found by tests/mutations.rs).
fn check_primitive_references(root: &gltf::json::Root) -> std::result::Result<(), String> {
    let n = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (k, prim) in mesh.primitives.iter().enumerate() {
            let targets = prim.targets.iter().flatten();
            let morphs = targets.flat_map(|t| [t.positions, t.normals, t.tangents]).flatten();
            let refs = prim.attributes.values().copied().chain(prim.indices).chain(morphs);
            if let Some(bad) = refs.map(|a| a.value()).find(|&a| a >= n) {
                return Err(format!(
                    "invalid glTF: meshes[{m}].primitives[{k}] names accessor {bad}, but the file has {n}"
                ));
            }
        }
    }
    Ok(())
}

/// A GLB's header length checked before the gltf crate subtracts the header from it
/// (a length under 12 bytes overflows there; fuzzing found it).
fn check_glb_header(bytes: &[u8]) -> std::result::Result<(), String> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let Some(len) = bytes.get(8..12) else {
        return Err(format!("a GLB header is 12 bytes; the file has {}", bytes.len()));
    };
    let declared = u32::from_le_bytes([len[0], len[1], len[2], len[3]]) as usize;
    if declared < 12 || declared > bytes.len() {
        return Err(format!(
            "the GLB header declares {declared} bytes, but the file has {} (and the header alone is 12)",
            bytes.len()
        ));
    }
    Ok(())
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

fn read_gltf(path: &Path, bytes: &[u8]) -> Result<RawMesh> {
    let bad = |m: String| Error::input(path, m);
    check_glb_header(bytes).map_err(|m| bad(format!("invalid glTF: {m}")))?;
    let gltf = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| bad(format!("invalid glTF: {e}")))?;
    let blob = gltf.blob.clone();
    let mut root = gltf.document.into_json();
    // Extensions drape reads itself are removed from the required list before the crate
    // validates the document; anything else required that drape cannot honour is refused.
    let mut quantized = false;
    let mut unsupported = Vec::new();
    root.extensions_required.retain(|e| match e.as_str() {
        "KHR_mesh_quantization" => {
            quantized = true;
            false
        }
        "KHR_draco_mesh_compression" | "EXT_meshopt_compression" => {
            unsupported.push(e.clone());
            true
        }
        _ => true,
    });
    if let Some(e) = unsupported.first() {
        return Err(bad(format!(
            "uses {e} (compressed geometry), which drape cannot decode; re-export it uncompressed (e.g. gltf-transform copy --no-draco, or Blender without Draco)"
        )));
    }
    let _ = quantized;
    check_primitive_references(&root).map_err(bad)?;
    let doc = gltf::Document::from_json(root).map_err(|e| bad(format!("invalid glTF: {e}")))?;
    for b in doc.buffers() {
        if let gltf::buffer::Source::Uri(uri) = b.source() {
            // the gltf crate percent-decodes a URI and unwraps the result as UTF-8
            // (gltf 1.4.1 import.rs:50): a %XX escape that is not UTF-8 would panic there
            if urlencoding::decode(uri).is_err() {
                return Err(bad(format!(
                    "buffer {} has a URI whose percent-escapes are not UTF-8 text",
                    b.index()
                )));
            }
            if !uri.starts_with("data:") && !safe_relative_uri(uri) {
                return Err(bad(format!(
                    "buffer {} has URI {uri:?}, which leaves the file's folder or is absolute; drape only reads buffers beside the file",
                    b.index()
                )));
            }
        }
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers =
        gltf::import_buffers(&doc, Some(base), blob).map_err(|e| bad(format!("cannot load glTF buffers: {e}")))?;

    // read once (it reads /proc/meminfo), not per accessor
    let budget = crate::budget::budget(None);
    let mut out = RawMesh::default();
    let (mut normals, mut uvs) = (Vec::new(), Vec::new());
    let (mut all_normals, mut all_uvs) = (true, true);
    // the node graph checked as a tree first (one parent a node, no cycle), so the walk
    // below visits each node once
    let tree_roots = root_nodes(&doc).map_err(bad)?;
    let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => {
            let nodes: Vec<gltf::Node> = doc.nodes().collect();
            tree_roots.iter().map(|&i| nodes[i].clone()).collect()
        }
    };
    let mut stack: Vec<(gltf::Node, Mat4)> = roots.into_iter().map(|n| (n, Mat4::IDENTITY)).collect();
    let mut seen = vec![false; doc.nodes().len()];
    while let Some((node, m)) = stack.pop() {
        if std::mem::replace(&mut seen[node.index()], true) {
            return Err(bad(format!(
                "node {} is reached twice (listed twice in the scene, or under a listed node)",
                node.index()
            )));
        }
        let parent = m;
        let m = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        for child in node.children() {
            stack.push((child, m));
        }
        let Some(mesh) = node.mesh() else { continue };
        let nmat = Mat3::from_mat4(m).inverse().transpose();
        let flip = m.determinant() < 0.0;
        for (pi, prim) in mesh.primitives().enumerate() {
            let what = |s: &str| bad(format!("mesh {} primitive {pi}: {s}", mesh.index()));
            let mode = prim.mode();
            if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
                continue; // points and lines are not surfaces to drape on
            }
            // the accessors read below (others are ignored, so not held to anything)
            let read = [
                ("POSITION", prim.get(&gltf::Semantic::Positions)),
                ("NORMAL", prim.get(&gltf::Semantic::Normals)),
                ("TEXCOORD_0", prim.get(&gltf::Semantic::TexCoords(0))),
                ("indices", prim.indices()),
            ];
            for (name, acc) in read.iter().filter_map(|(n, a)| a.as_ref().map(|a| (n, a))) {
                use gltf::accessor::Dimensions;
                let want = match *name {
                    "POSITION" | "NORMAL" => Dimensions::Vec3,
                    "TEXCOORD_0" => Dimensions::Vec2,
                    _ => Dimensions::Scalar,
                };
                check_accessor(acc, want, &buffers, budget).map_err(|m| what(&format!("{name}: {m}")))?;
            }
            let pos_acc = prim
                .get(&gltf::Semantic::Positions)
                .ok_or_else(|| what("has no POSITION"))?;
            let pos = read_floats::<3>(pos_acc, &buffers).ok_or_else(|| what("POSITION cannot be read"))?;
            let base = out.positions.len() as u32;
            let count = pos.len() as u32;
            out.positions
                .extend(pos.iter().map(|p| m.transform_point3(Vec3::from(*p))));
            match prim
                .get(&gltf::Semantic::Normals)
                .and_then(|a| read_floats::<3>(a, &buffers))
            {
                Some(n) if n.len() == pos.len() => {
                    normals.extend(n.iter().map(|v| (nmat * Vec3::from(*v)).normalize_or_zero()))
                }
                _ => all_normals = false,
            }
            match prim
                .get(&gltf::Semantic::TexCoords(0))
                .and_then(|a| read_floats::<2>(a, &buffers))
            {
                Some(t) if t.len() == pos.len() => uvs.extend(t.iter().map(|v| Vec2::from(*v))),
                _ => all_uvs = false,
            }
            let indices: Vec<u32> = match prim.indices() {
                Some(acc) => {
                    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d.0[..]);
                    let it = match acc.data_type() {
                        gltf::accessor::DataType::U8 => {
                            gltf::accessor::Iter::<u8>::new(acc.clone(), get).map(|i| i.map(u32::from).collect())
                        }
                        gltf::accessor::DataType::U16 => {
                            gltf::accessor::Iter::<u16>::new(acc.clone(), get).map(|i| i.map(u32::from).collect())
                        }
                        gltf::accessor::DataType::U32 => {
                            gltf::accessor::Iter::<u32>::new(acc.clone(), get).map(|i| i.collect())
                        }
                        _ => None,
                    };
                    it.ok_or_else(|| what("indices cannot be read"))?
                }
                None => (0..count).collect(),
            };
            let indices = match mode {
                Mode::TriangleStrip => (0..indices.len().saturating_sub(2))
                    .flat_map(|i| {
                        let t = [indices[i], indices[i + 1], indices[i + 2]];
                        if i % 2 == 0 {
                            t
                        } else {
                            [t[1], t[0], t[2]]
                        }
                    })
                    .collect(),
                Mode::TriangleFan => (1..indices.len().saturating_sub(1))
                    .flat_map(|i| [indices[0], indices[i], indices[i + 1]])
                    .collect(),
                _ => indices,
            };
            if !indices.len().is_multiple_of(3) {
                return Err(what("index count is not a multiple of 3"));
            }
            for t in indices.chunks_exact(3) {
                if t.iter().any(|&i| i >= count) {
                    return Err(what(&format!(
                        "index {} out of range for {count} vertices",
                        t.iter().max().unwrap()
                    )));
                }
                let tri = [base + t[0], base + t[1], base + t[2]];
                out.triangles.push(if flip { [tri[0], tri[2], tri[1]] } else { tri });
            }
        }
    }
    if out.triangles.is_empty() {
        return Err(bad("the default scene has no triangle mesh".into()));
    }
    out.normals = all_normals.then_some(normals);
    out.uvs = all_uvs.then_some(uvs);
    Ok(out)
}
