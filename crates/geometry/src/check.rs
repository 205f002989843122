//! Mesh checks a printer and a physics engine need: closedness, manifoldness, connected
//! components, mass properties and a wall-thickness estimate.

use std::collections::HashMap;

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

use crate::mesh::Mesh;

/// What the edge and vertex structure of a mesh says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Topology {
    /// Every edge is shared by exactly two triangles that traverse it in opposite directions.
    pub watertight: bool,
    /// Watertight, and the triangles around every vertex form a single fan.
    pub manifold: bool,
    /// Connected components, counting triangles that share a vertex as connected.
    pub components: usize,
    pub boundary_edges: usize,
    pub non_manifold_edges: usize,
}

pub fn topology(mesh: &Mesh) -> Topology {
    // Directed edge -> how often it appears.
    let mut directed: HashMap<(u32, u32), u32> = HashMap::with_capacity(mesh.triangles.len() * 3);
    for t in &mesh.triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            *directed.entry((a, b)).or_default() += 1;
        }
    }
    let (mut boundary_edges, mut non_manifold_edges) = (0, 0);
    for (&(a, b), &count) in &directed {
        let twin = directed.get(&(b, a)).copied().unwrap_or(0);
        if count > 1 || twin > 1 {
            non_manifold_edges += 1;
        } else if twin == 0 {
            boundary_edges += 1;
        }
    }
    let watertight = !mesh.triangles.is_empty() && boundary_edges == 0 && non_manifold_edges == 0;
    let manifold = watertight && vertex_fans_are_single(mesh);
    Topology {
        watertight,
        manifold,
        components: components(mesh),
        boundary_edges,
        non_manifold_edges,
    }
}

/// In a watertight mesh, each vertex's outgoing edges link into one cycle when the fan is
/// a disk; two touching cones (a "bow tie" vertex) make two cycles.
fn vertex_fans_are_single(mesh: &Mesh) -> bool {
    // For vertex v and each triangle (v, a, b) in rotation order: a -> b around v.
    let mut next: HashMap<(u32, u32), u32> = HashMap::with_capacity(mesh.triangles.len() * 3);
    let mut degree = vec![0u32; mesh.vertices.len()];
    for t in &mesh.triangles {
        for k in 0..3 {
            let (v, a, b) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            next.insert((v, a), b);
            degree[v as usize] += 1;
        }
    }
    let mut seen = vec![false; mesh.vertices.len()];
    for t in &mesh.triangles {
        for k in 0..3 {
            let (v, start) = (t[k], t[(k + 1) % 3]);
            if std::mem::replace(&mut seen[v as usize], true) {
                continue;
            }
            let (mut cur, mut steps) = (start, 0u32);
            loop {
                steps += 1;
                match next.get(&(v, cur)) {
                    Some(&n) if n == start => break,
                    Some(&n) if steps <= degree[v as usize] => cur = n,
                    _ => return false,
                }
            }
            if steps != degree[v as usize] {
                return false;
            }
        }
    }
    true
}

fn components(mesh: &Mesh) -> usize {
    let mut parent: Vec<u32> = (0..mesh.vertices.len() as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    for t in &mesh.triangles {
        let r0 = find(&mut parent, t[0]);
        for &v in &t[1..] {
            let r = find(&mut parent, v);
            parent[r as usize] = r0;
        }
    }
    let mut used = vec![false; mesh.vertices.len()];
    mesh.triangles.iter().flatten().for_each(|&v| used[v as usize] = true);
    (0..mesh.vertices.len() as u32)
        .filter(|&v| used[v as usize] && find(&mut parent, v) == v)
        .count()
}

/// Edges where the two triangles face almost opposite ways (a turn of more than ~155
/// degrees): a triangle folded over its neighbour, which a printer slicer reads as a
/// self-intersection. Clean tools have none; a knife edge thinner than the grid could.
pub fn folded_edges(mesh: &Mesh) -> usize {
    let normals: Vec<DVec3> = (0..mesh.triangles.len())
        .map(|t| {
            let [a, b, c] = mesh.triangle(t);
            (b - a).cross(c - a).normalize_or_zero()
        })
        .collect();
    let mut faces_of: HashMap<(u32, u32), usize> = HashMap::with_capacity(mesh.triangles.len() * 3);
    let mut folds = 0;
    for (f, t) in mesh.triangles.iter().enumerate() {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            // Each undirected edge is seen from both of its faces; compare at the second.
            if let Some(g) = faces_of.remove(&(b, a)) {
                if normals[f].dot(normals[g]) < -0.9 {
                    folds += 1;
                }
            } else {
                faces_of.insert((a, b), f);
            }
        }
    }
    folds
}

/// Mass, centre of mass and inertia tensor (about the centre of mass) of a closed mesh.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MassProperties {
    pub volume: f64,
    pub mass: f64,
    pub center_of_mass: DVec3,
    /// Row-major 3x3 inertia tensor in kg m^2 about the centre of mass, in the mesh frame.
    pub inertia: [[f64; 3]; 3],
}

/// Integrates over signed tetrahedra from the origin to each triangle (the divergence theorem,
/// as in Eberly's "Polyhedral Mass Properties"), in f64.
pub fn mass_properties(mesh: &Mesh, density: f64) -> MassProperties {
    // Integrals of 1, x, y, z, x^2, y^2, z^2, xy, yz, zx over the solid.
    let mut s = [0.0f64; 10];
    for t in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.triangle(t);
        let d = a.dot(b.cross(c)); // 6 x signed tetra volume
        s[0] += d / 6.0;
        let sum = a + b + c;
        s[1] += d * sum.x / 24.0;
        s[2] += d * sum.y / 24.0;
        s[3] += d * sum.z / 24.0;
        // Second moments of a tetrahedron with a vertex at the origin.
        let sq = |i: usize, j: usize| {
            let (ai, bi, ci) = (a[i], b[i], c[i]);
            let (aj, bj, cj) = (a[j], b[j], c[j]);
            (2.0 * (ai * aj + bi * bj + ci * cj)
                + ai * bj
                + aj * bi
                + ai * cj
                + aj * ci
                + bi * cj
                + bj * ci)
                * d
                / 120.0
        };
        s[4] += sq(0, 0);
        s[5] += sq(1, 1);
        s[6] += sq(2, 2);
        s[7] += sq(0, 1);
        s[8] += sq(1, 2);
        s[9] += sq(2, 0);
    }
    let volume = s[0];
    let sign = volume.signum();
    let volume = volume.abs();
    let mass = volume * density;
    if volume <= f64::EPSILON {
        return MassProperties {
            volume,
            mass,
            center_of_mass: DVec3::ZERO,
            inertia: [[0.0; 3]; 3],
        };
    }
    let com = DVec3::new(s[1], s[2], s[3]) * sign / volume;
    let (xx, yy, zz) = (s[4] * sign, s[5] * sign, s[6] * sign);
    let (xy, yz, zx) = (s[7] * sign, s[8] * sign, s[9] * sign);
    // Inertia about the origin, then shifted to the centre of mass (parallel axis theorem).
    let about_origin = DMat3::from_cols_array(&[
        yy + zz,
        -xy,
        -zx, //
        -xy,
        xx + zz,
        -yz, //
        -zx,
        -yz,
        xx + yy,
    ]) * density;
    let shift = DMat3::from_diagonal(DVec3::splat(com.length_squared()))
        - DMat3::from_cols(com * com.x, com * com.y, com * com.z);
    let about_com = about_origin - shift * mass;
    let cols = about_com.to_cols_array_2d();
    MassProperties { volume, mass, center_of_mass: com, inertia: cols }
}

/// The thinnest wall, estimated by casting a ray inward from every face centre and taking
/// the area-weighted 1st percentile of the hit distances, which ignores the handful of
/// grazing rays near sharp edges that a plain minimum would report.
pub fn wall_thickness(mesh: &Mesh) -> Option<f64> {
    use parry3d::math::Vector;
    use parry3d::query::{Ray, RayCast};
    use parry3d::shape::TriMesh;

    let vertices: Vec<Vector> =
        mesh.vertices.iter().map(|v| Vector::new(v.x as f32, v.y as f32, v.z as f32)).collect();
    let trimesh = TriMesh::new(vertices, mesh.triangles.clone()).ok()?;
    let extent = mesh.aabb().extents().max_element();
    let mut samples: Vec<(f64, f64)> = Vec::with_capacity(mesh.triangles.len());
    for t in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.triangle(t);
        let n = (b - a).cross(c - a);
        let area = n.length() * 0.5;
        if area <= 0.0 {
            continue;
        }
        let inward = -n.normalize();
        let centre = (a + b + c) / 3.0;
        // Start just inside so the ray does not hit its own face.
        let start = centre + inward * (extent * 1e-6);
        let ray = Ray::new(
            Vector::new(start.x as f32, start.y as f32, start.z as f32),
            Vector::new(inward.x as f32, inward.y as f32, inward.z as f32),
        );
        if let Some(toi) = trimesh.cast_local_ray(&ray, extent as f32 * 2.0, false) {
            samples.push((f64::from(toi) + extent * 1e-6, area));
        }
    }
    if samples.is_empty() {
        return None;
    }
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = samples.iter().map(|s| s.1).sum();
    let mut acc = 0.0;
    for &(d, w) in &samples {
        acc += w;
        if acc >= total * 0.01 {
            return Some(d);
        }
    }
    samples.last().map(|s| s.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::Primitive;

    #[test]
    fn box_mass_properties_match_the_formulas() {
        let (sx, sy, sz) = (0.1, 0.2, 0.3);
        let m =
            Primitive::Cube { size: [sx, sy, sz] }.mesh(8).translated(DVec3::new(1.0, 2.0, 3.0));
        let p = mass_properties(&m, 1000.0);
        let mass = sx * sy * sz * 1000.0;
        assert!((p.mass - mass).abs() < 1e-9);
        assert!((p.center_of_mass - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-9);
        let ixx = mass / 12.0 * (sy * sy + sz * sz);
        let izz = mass / 12.0 * (sx * sx + sy * sy);
        assert!((p.inertia[0][0] - ixx).abs() < 1e-9, "{:?}", p.inertia);
        assert!((p.inertia[2][2] - izz).abs() < 1e-9);
        assert!(p.inertia[0][1].abs() < 1e-9);
    }

    #[test]
    fn cylinder_inertia_is_close_to_the_formula() {
        let (r, h) = (0.02, 0.15);
        let p = mass_properties(&Primitive::Cylinder { radius: r, height: h }.mesh(256), 1000.0);
        let izz = p.mass * r * r / 2.0;
        let ixx = p.mass * (3.0 * r * r + h * h) / 12.0;
        assert!((p.inertia[2][2] - izz).abs() / izz < 1e-3);
        assert!((p.inertia[0][0] - ixx).abs() / ixx < 1e-3);
    }

    #[test]
    fn a_folded_triangle_is_found() {
        let cube = Primitive::Cube { size: [0.1; 3] }.mesh(8);
        assert_eq!(folded_edges(&cube), 0);
        // Push one corner through the opposite face: its triangles fold over.
        let mut dented = cube;
        dented.vertices[7] = DVec3::new(0.05, 0.05, -0.2);
        assert!(folded_edges(&dented) > 0);
    }

    #[test]
    fn two_separate_boxes_are_two_components() {
        let mut m = Primitive::Cube { size: [0.1; 3] }.mesh(8);
        m.append(&Primitive::Cube { size: [0.1; 3] }.mesh(8).translated(DVec3::X));
        let t = topology(&m);
        assert_eq!(t.components, 2);
        assert!(t.watertight && t.manifold);
    }

    #[test]
    fn an_open_mesh_is_not_watertight() {
        let mut m = Primitive::Cube { size: [0.1; 3] }.mesh(8);
        m.triangles.pop();
        let t = topology(&m);
        assert!(!t.watertight && !t.manifold);
        assert_eq!(t.boundary_edges, 3);
    }

    #[test]
    fn boxes_sharing_one_corner_vertex_are_not_manifold() {
        // Two cubes whose corners are welded into one vertex: closed edges, bow-tie vertex.
        let a = Primitive::Cube { size: [0.1; 3] }.mesh(8);
        let b = a.clone().translated(DVec3::splat(0.1));
        let mut m = a;
        m.append(&b);
        let m = m.welded(1e-9);
        let t = topology(&m);
        assert!(t.watertight, "{t:?}");
        assert!(!t.manifold, "{t:?}");
        assert_eq!(t.components, 1);
    }

    #[test]
    fn wall_thickness_of_a_tube_is_its_wall() {
        let tube = Primitive::Tube { outer_radius: 0.03, length: 0.1, thickness: 0.004 }.mesh(128);
        let t = wall_thickness(&tube).expect("a closed mesh has walls");
        assert!((t - 0.004).abs() < 0.0008, "{t}");
    }
}
