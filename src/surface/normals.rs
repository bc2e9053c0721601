//! Vertex normals for meshes that have none: angle-weighted face normals, smoothed only
//! across edges whose faces meet within a crease angle (vertices are split at creases).

use std::collections::HashMap;

use glam::Vec3;

use super::mesh_io::RawMesh;

/// Unit normal and corner angles (radians) of a triangle; `None` when degenerate.
fn face(p: [Vec3; 3]) -> Option<(Vec3, [f32; 3])> {
    let n = (p[1] - p[0]).cross(p[2] - p[0]);
    if n.length_squared() <= 0.0 || !n.is_finite() {
        return None;
    }
    let angle = |a: Vec3, b: Vec3, c: Vec3| (b - a).normalize_or_zero().angle_between((c - a).normalize_or_zero());
    Some((
        n.normalize(),
        [
            angle(p[0], p[1], p[2]),
            angle(p[1], p[2], p[0]),
            angle(p[2], p[0], p[1]),
        ],
    ))
}

/// Gives `mesh` angle-weighted vertex normals, smooth across edges whose faces differ by
/// less than `crease_deg` degrees (180 = smooth everywhere). Corners on either side of a
/// crease get separate vertices. Degenerate triangles take their neighbours' normal;
/// a vertex with no usable face gets +Y. Returns the number of vertices split off.
pub fn generate(mesh: &mut RawMesh, crease_deg: f32) -> usize {
    let faces: Vec<Option<(Vec3, [f32; 3])>> = mesh
        .triangles
        .iter()
        .map(|t| face(t.map(|i| mesh.positions[i as usize])))
        .collect();
    // faces around each position (welded by exact position, so split OBJ/glTF vertices smooth too)
    let mut key_of = HashMap::new();
    let keys: Vec<usize> = mesh
        .positions
        .iter()
        .map(|p| {
            let n = key_of.len();
            *key_of.entry(p.to_array().map(f32::to_bits)).or_insert(n)
        })
        .collect();
    let mut around: Vec<Vec<(usize, usize)>> = vec![Vec::new(); key_of.len()];
    for (f, t) in mesh.triangles.iter().enumerate() {
        for (c, &v) in t.iter().enumerate() {
            around[keys[v as usize]].push((f, c));
        }
    }
    let crease = crease_deg.clamp(0.0, 180.0).to_radians();
    let cos_crease = crease.cos();
    // Per position, the angle-weighted sum of all its faces, and whether every pair of
    // them lies within the crease angle (each within half of it of their mean
    // direction): then every corner there takes that sum, and a vertex of valence k
    // costs k, not k^2 (a fan of 300 000 triangles around one vertex).
    let smooth: Vec<Option<Vec3>> = around
        .iter()
        .map(|fs| {
            let mut sum = Vec3::ZERO;
            let mut mean = Vec3::ZERO;
            for &(g, gc) in fs {
                if let Some((n, angles)) = faces[g] {
                    sum += n * angles[gc];
                    mean += n;
                }
            }
            let mean = mean.try_normalize()?;
            let spread = fs
                .iter()
                .filter_map(|&(g, _)| faces[g].map(|f| f.0.dot(mean).clamp(-1.0, 1.0).acos()))
                .fold(0.0f32, f32::max);
            // every face usable, and a margin for rounding in the pairwise test below
            let all_faces = fs.iter().all(|&(g, _)| faces[g].is_some());
            (all_faces && 2.0 * spread + 1e-4 <= crease).then_some(sum)
        })
        .collect();
    // positions of high valence where the faces are not all within the crease of each
    // other: a tree over their normals answers each corner's crease query in about
    // sqrt(k) steps instead of k (a wavy fan of 300 000 triangles ran for minutes)
    let trees: HashMap<usize, NormalTree> = around
        .iter()
        .enumerate()
        .filter(|&(k, fs)| fs.len() > TREE_VALENCE && smooth[k].is_none())
        .map(|(k, fs)| {
            let items = fs
                .iter()
                .filter_map(|&(g, gc)| faces[g].map(|(n, angles)| (n, n * angles[gc])))
                .collect();
            (k, NormalTree::new(items))
        })
        .collect();
    let mut new_positions = Vec::new();
    let mut new_normals = Vec::new();
    let mut new_uvs = mesh.uvs.as_ref().map(|_| Vec::new());
    let mut remap: HashMap<(u32, [u32; 3]), u32> = HashMap::new();
    let mut triangles = mesh.triangles.clone();
    for (f, t) in mesh.triangles.iter().enumerate() {
        for (c, &v) in t.iter().enumerate() {
            let own = faces[f].map(|x| x.0);
            let at = keys[v as usize];
            let sum = match (smooth[at], trees.get(&at)) {
                (Some(all), _) => all,
                (None, Some(tree)) => match own {
                    Some(o) => tree.sum_within(o, cos_crease),
                    None => tree.total(),
                },
                (None, None) => {
                    let mut sum = Vec3::ZERO;
                    for &(g, gc) in &around[keys[v as usize]] {
                        if let Some((n, angles)) = faces[g] {
                            if own.is_none_or(|o| o.dot(n) >= cos_crease) {
                                sum += n * angles[gc];
                            }
                        }
                    }
                    sum
                }
            };
            let n = sum.try_normalize().or(own).unwrap_or(Vec3::Y);
            let key = (v, n.to_array().map(f32::to_bits));
            let idx = *remap.entry(key).or_insert_with(|| {
                new_positions.push(mesh.positions[v as usize]);
                new_normals.push(n);
                if let (Some(out), Some(uv)) = (new_uvs.as_mut(), mesh.uvs.as_ref()) {
                    out.push(uv[v as usize]);
                }
                (new_positions.len() - 1) as u32
            });
            triangles[f][c] = idx;
        }
    }
    let split = new_positions.len().saturating_sub(mesh.positions.len());
    mesh.positions = new_positions;
    mesh.normals = Some(new_normals);
    mesh.uvs = new_uvs;
    mesh.triangles = triangles;
    split
}

/// Valence past which a position's crease queries go through a [`NormalTree`].
const TREE_VALENCE: usize = 512;

/// Faces around one position, as (unit normal, angle-weighted normal), in a k-d tree
/// over the normals whose nodes keep their box and the sum of their weighted normals:
/// the sum over the faces within a crease of a direction adds whole nodes that lie
/// inside the crease and skips those outside, looking at single faces only along the
/// crease's boundary.
struct NormalTree {
    /// Items in tree order: each node covers a contiguous range.
    items: Vec<(Vec3, Vec3)>,
    /// Nodes, the root first: box of the normals, sum of the weighted normals, the
    /// item range, and the two children (None at a leaf).
    nodes: Vec<TreeNode>,
}

struct TreeNode {
    lo: Vec3,
    hi: Vec3,
    sum: Vec3,
    range: std::ops::Range<usize>,
    children: Option<(usize, usize)>,
}

/// Items a leaf holds at most.
const TREE_LEAF: usize = 8;

impl NormalTree {
    fn new(mut items: Vec<(Vec3, Vec3)>) -> NormalTree {
        let mut nodes = Vec::new();
        // built iteratively: (node index to fill, range)
        let mut todo: Vec<std::ops::Range<usize>> = Vec::new();
        todo.push(0..items.len());
        let mut slots = vec![usize::MAX];
        while let Some(range) = todo.pop() {
            let slot = slots.pop().expect("a slot per range");
            let part = &mut items[range.clone()];
            let (mut lo, mut hi, mut sum) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN), Vec3::ZERO);
            for (n, w) in part.iter() {
                (lo, hi, sum) = (lo.min(*n), hi.max(*n), sum + *w);
            }
            let index = nodes.len();
            nodes.push(TreeNode {
                lo,
                hi,
                sum,
                range: range.clone(),
                children: None,
            });
            if slot != usize::MAX {
                // the parent's children are pushed in order: left then right
                let parent: &mut TreeNode = &mut nodes[slot];
                parent.children = Some(match parent.children {
                    None => (index, usize::MAX),
                    Some((l, _)) => (l, index),
                });
            }
            if part.len() > TREE_LEAF {
                let axis = (hi - lo).max_position();
                let mid = part.len() / 2;
                part.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
                let split = range.start + mid;
                // right first onto the stack, so the left is built (and linked) first
                todo.push(split..range.end);
                slots.push(index);
                todo.push(range.start..split);
                slots.push(index);
            }
        }
        NormalTree { items, nodes }
    }

    /// The sum of every weighted normal.
    fn total(&self) -> Vec3 {
        self.nodes.first().map_or(Vec3::ZERO, |n| n.sum)
    }

    /// The sum of the weighted normals of the faces whose normal `n` has
    /// `n . dir >= cos_crease`.
    fn sum_within(&self, dir: Vec3, cos_crease: f32) -> Vec3 {
        let mut sum = Vec3::ZERO;
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            let Some(node) = self.nodes.get(i) else { continue };
            // the least and most n . dir over the node's box
            let (a, b) = (node.lo * dir, node.hi * dir);
            let (least, most) = (a.min(b).element_sum(), a.max(b).element_sum());
            if most < cos_crease {
                continue;
            }
            if least >= cos_crease {
                sum += node.sum;
                continue;
            }
            match node.children {
                Some((l, r)) => stack.extend([l, r]),
                None => {
                    for (n, w) in &self.items[node.range.clone()] {
                        if n.dot(dir) >= cos_crease {
                            sum += *w;
                        }
                    }
                }
            }
        }
        sum
    }
}

/// Replaces zero-length or non-finite normals of `mesh` (e.g. from a file) by generated
/// ones; returns how many were replaced.
pub fn repair(mesh: &mut RawMesh) -> usize {
    let Some(normals) = mesh.normals.as_mut() else {
        return 0;
    };
    let mut bad = 0;
    let mut acc = vec![Vec3::ZERO; normals.len()];
    for t in &mesh.triangles {
        let p = t.map(|i| mesh.positions[i as usize]);
        let n = (p[1] - p[0]).cross(p[2] - p[0]);
        if n.is_finite() {
            for &i in t {
                acc[i as usize] += n;
            }
        }
    }
    for (n, a) in normals.iter_mut().zip(acc) {
        match n.try_normalize() {
            Some(u) => *n = u,
            None => {
                *n = a.try_normalize().unwrap_or(Vec3::Y);
                bad += 1;
            }
        }
    }
    bad
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fan_of_300k_triangles_around_one_vertex_is_linear() {
        // one vertex shared by every face: k^2 corner-face visits would be 9e10
        let n = 300_000u32;
        let mut positions = vec![Vec3::ZERO];
        positions.extend((0..n).map(|k| {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            Vec3::new(a.cos(), 0.0, -a.sin())
        }));
        let triangles = (0..n).map(|k| [0, k + 1, (k + 1) % n + 1]).collect();
        let mut mesh = RawMesh {
            positions,
            normals: None,
            uvs: None,
            triangles,
        };
        let t = std::time::Instant::now();
        generate(&mut mesh, 180.0);
        let normals = mesh.normals.unwrap();
        assert!(
            normals.iter().all(|n| n.abs_diff_eq(Vec3::Y, 1e-5)),
            "a flat fan faces +Y"
        );
        // a hang guard, not a benchmark: quadratic took minutes
        assert!(t.elapsed().as_secs() < 30, "{:?}", t.elapsed());
    }

    /// A fan around the origin whose rim waves up and down, so its faces are not all
    /// within the crease of each other: the centre's corners take the tree's sums.
    fn wavy_fan(n: u32) -> RawMesh {
        let mut positions = vec![Vec3::ZERO];
        positions.extend((0..n).map(|k| {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            Vec3::new(a.cos(), 0.6 * (7.0 * a).sin(), -a.sin())
        }));
        RawMesh {
            positions,
            normals: None,
            uvs: None,
            triangles: (0..n).map(|k| [0, k + 1, (k + 1) % n + 1]).collect(),
        }
    }

    #[test]
    fn a_wavy_fan_gets_the_pairwise_crease_sums() {
        let crease = 60.0f32;
        let mut mesh = wavy_fan(6000);
        let faces: Vec<(Vec3, [f32; 3])> = mesh
            .triangles
            .iter()
            .map(|t| face(t.map(|i| mesh.positions[i as usize])).unwrap())
            .collect();
        let spread = faces
            .iter()
            .map(|f| f.0.angle_between(faces[0].0))
            .fold(0.0f32, f32::max);
        assert!(
            spread.to_degrees() > crease,
            "the fan must not be all within the crease"
        );
        let original = mesh.triangles.clone();
        generate(&mut mesh, crease);
        let normals = mesh.normals.as_ref().unwrap();
        let cos = crease.to_radians().cos();
        for (f, t) in mesh.triangles.iter().enumerate() {
            assert_eq!(mesh.positions[t[0] as usize], Vec3::ZERO);
            // the centre corner, by the definition: every face within the crease
            let own = faces[f].0;
            let want: Vec3 = faces
                .iter()
                .zip(&original)
                .filter(|(g, _)| own.dot(g.0) >= cos)
                .map(|(g, _)| g.0 * g.1[0])
                .sum::<Vec3>()
                .normalize();
            let got = normals[t[0] as usize];
            assert!(got.abs_diff_eq(want, 1e-5), "face {f}: {got} vs {want}");
        }
        // and the 300 000-triangle version ends (pairwise, it ran for minutes)
        let t = std::time::Instant::now();
        let mut big = wavy_fan(300_000);
        generate(&mut big, crease);
        assert!(big.normals.unwrap().iter().all(|n| n.is_finite()));
        assert!(t.elapsed().as_secs() < 30, "a hang guard: {:?}", t.elapsed());
    }

    fn cube_corner() -> RawMesh {
        // two faces of a cube meeting at a right angle along the x axis
        RawMesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(0.0, 1.0, 0.0),
            ],
            normals: None,
            uvs: None,
            triangles: vec![[0, 2, 1], [0, 1, 3]],
        }
    }

    #[test]
    fn creases_split_and_smooth_angles_blend() {
        let mut m = cube_corner();
        let split = generate(&mut m, 60.0);
        assert_eq!(split, 2, "the two shared vertices split");
        let n = m.normals.as_ref().unwrap();
        assert!(n.iter().all(|v| (v.length() - 1.0).abs() < 1e-6));
        assert!(
            n.iter()
                .all(|v| v.abs_diff_eq(Vec3::Y, 1e-6) || v.abs_diff_eq(Vec3::Z, 1e-6)),
            "{n:?}"
        );
        let mut m = cube_corner();
        assert_eq!(generate(&mut m, 180.0), 0);
        let shared = m.normals.as_ref().unwrap()[0];
        assert!(
            (shared - Vec3::new(0.0, 1.0, 1.0).normalize()).length() < 1e-5,
            "{shared}"
        );
    }

    #[test]
    fn degenerate_faces_get_a_defined_normal() {
        let mut m = RawMesh {
            positions: vec![Vec3::ZERO, Vec3::ZERO, Vec3::X, Vec3::new(5.0, 5.0, 5.0)],
            normals: None,
            uvs: None,
            triangles: vec![[0, 1, 2], [3, 3, 3]],
        };
        generate(&mut m, 60.0);
        assert!(m
            .normals
            .unwrap()
            .iter()
            .all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-6));
    }
}
