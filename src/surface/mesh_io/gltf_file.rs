//! glTF 2.0 (`.gltf`, `.glb`) through the gltf crate: every accessor, view, buffer and
//! node checked before the crate reads it, then every triangle primitive of the default
//! scene with its node transforms.

use std::path::{Component, Path};

use glam::{Mat3, Mat4, Vec2, Vec3};
use gltf::mesh::Mode;

use super::RawMesh;
use crate::error::{Error, Result};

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

/// The bytes of every buffer of `doc`: the GLB's binary chunk (`blob`), a base64 data URI,
/// or a file beside the glTF (`base`, its folder; a URI that leaves it, is absolute or
/// has a scheme is refused). Each is zero-padded to a multiple of 4 bytes, as glTF
/// aligns accessors.
fn load_buffers(
    doc: &gltf::Document,
    base: &Path,
    mut blob: Option<Vec<u8>>,
) -> std::result::Result<Vec<Vec<u8>>, String> {
    use base64::Engine;
    let mut out = Vec::new();
    for b in doc.buffers() {
        let i = b.index();
        let mut data = match b.source() {
            gltf::buffer::Source::Bin => blob
                .take()
                .ok_or_else(|| format!("buffer {i} refers to the binary chunk, which the file does not have"))?,
            gltf::buffer::Source::Uri(uri) => match uri.strip_prefix("data:") {
                Some(rest) => {
                    let (_, encoded) = rest
                        .split_once(";base64,")
                        .ok_or_else(|| format!("buffer {i}: a data URI must be base64 (data:...;base64,...)"))?;
                    base64::engine::general_purpose::STANDARD
                        .decode(encoded)
                        .map_err(|e| format!("buffer {i}: its data URI is not base64: {e}"))?
                }
                None => {
                    let decoded = urlencoding::decode(uri)
                        .map_err(|_| format!("buffer {i} has a URI whose percent-escapes are not UTF-8 text"))?;
                    if !safe_relative_uri(uri) {
                        return Err(format!(
                            "buffer {i} has URI {uri:?}, which leaves the file's folder or is absolute; drape only reads buffers beside the file"
                        ));
                    }
                    let file = base.join(decoded.as_ref());
                    std::fs::read(&file).map_err(|e| format!("buffer {i}: {}: {e}", file.display()))?
                }
            },
        };
        while !data.len().is_multiple_of(4) {
            data.push(0);
        }
        out.push(data);
    }
    Ok(out)
}

/// Reads float vectors of `N` components from an accessor of any component type allowed
/// by glTF and KHR_mesh_quantization (normalized integers are mapped to -1..1 / 0..1).
fn read_floats<const N: usize>(accessor: gltf::Accessor, buffers: &[Vec<u8>]) -> Option<Vec<[f32; N]>>
where
    [f32; N]: gltf::accessor::Item,
    [i8; N]: gltf::accessor::Item,
    [u8; N]: gltf::accessor::Item,
    [i16; N]: gltf::accessor::Item,
    [u16; N]: gltf::accessor::Item,
{
    use gltf::accessor::{DataType, Iter};
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d[..]);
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
    buffers: &[Vec<u8>],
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
    let have = buffers.get(view.buffer().index()).map_or(0, |b| b.len() as u64);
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

pub(super) fn read_gltf(path: &Path, bytes: &[u8]) -> Result<RawMesh> {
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
    let base = path.parent().unwrap_or(Path::new("."));
    let buffers = load_buffers(&doc, base, blob).map_err(bad)?;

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
                    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| &d[..]);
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
