//! Field to triangle mesh: surface nets with exact edge crossings, then quadric-error
//! simplification to a face budget (meshoptimizer).
//!
//! Surface nets puts one vertex in every cell the surface passes through, at the mean of the
//! points where the surface crosses the cell's edges, and joins the four cells around every
//! lattice edge with a sign change by a quad. The fast-surface-nets crate reads one scalar
//! per sample; here each edge reads the distance channel of its own axis, which holds the
//! exact ray crossing, so the placement does not depend on a distance estimate.

use glam::DVec3;

use crate::grid::{Field, Grid, OUTSIDE};
use crate::mesh::Mesh;

/// The closed surface of a field; an empty field gives an empty mesh.
pub(crate) fn extract(grid: &Grid, field: &Field) -> Mesh {
    if field.occupied() == 0 {
        return Mesh::default();
    }
    // One sample of padding on every side, outside the solid, closes the surface where the
    // field's box (or the lattice) ends.
    let n = field.dims.map(|d| d + 2);
    let stride = [1, n[0], n[0] * n[1]];
    let mut values = vec![OUTSIDE; n[0] * n[1] * n[2]];
    for z in 0..field.dims[2] {
        for y in 0..field.dims[1] {
            let src = field.dims[0] * (y + field.dims[1] * z);
            let dst = 1 + stride[1] * (y + 1) + stride[2] * (z + 1);
            values[dst..dst + field.dims[0]]
                .copy_from_slice(&field.values[src..src + field.dims[0]]);
        }
    }
    let inside: Vec<bool> = values.iter().map(|v| v[0] < 0.0).collect();

    // Cells are indexed like their lowest corner sample.
    let mut cell_vertex = vec![u32::MAX; values.len()];
    let mut vertices = Vec::new();
    let corner = |k: usize| [k & 1, (k >> 1) & 1, (k >> 2) & 1];
    for z in 0..n[2] - 1 {
        for y in 0..n[1] - 1 {
            for x in 0..n[0] - 1 {
                let base = x + stride[1] * y + stride[2] * z;
                let at = |k: usize| {
                    let c = corner(k);
                    base + c[0] + stride[1] * c[1] + stride[2] * c[2]
                };
                let first = inside[base];
                if (1..8).all(|k| inside[at(k)] == first) {
                    continue;
                }
                let (mut sum, mut count) = (DVec3::ZERO, 0.0);
                for k in 0..8 {
                    for a in 0..3 {
                        if k & (1 << a) != 0 {
                            continue;
                        }
                        let (i, j) = (at(k), at(k | (1 << a)));
                        if inside[i] == inside[j] {
                            continue;
                        }
                        let (vi, vj) = (f64::from(values[i][a]), f64::from(values[j][a]));
                        let t = (vi / (vi - vj)).clamp(0.0, 1.0);
                        let c = corner(k);
                        let mut p = DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64);
                        p[a] += t;
                        sum += p;
                        count += 1.0;
                    }
                }
                cell_vertex[base] = vertices.len() as u32;
                vertices.push(DVec3::new(x as f64, y as f64, z as f64) + sum / count);
            }
        }
    }

    let mut triangles = Vec::with_capacity(vertices.len() * 2);
    for z in 1..n[2] - 1 {
        for y in 1..n[1] - 1 {
            for x in 1..n[0] - 1 {
                let p = x + stride[1] * y + stride[2] * z;
                for a in 0..3 {
                    let q = p + stride[a];
                    if inside[p] == inside[q] {
                        continue;
                    }
                    let (u, v) = (stride[(a + 1) % 3], stride[(a + 2) % 3]);
                    // The four cells around the edge, counter-clockwise seen from +a.
                    let mut quad = [p - u - v, p - v, p, p - u].map(|c| cell_vertex[c]);
                    if !inside[p] {
                        quad.reverse();
                    }
                    let d = |i: usize, j: usize| {
                        vertices[quad[i] as usize].distance_squared(vertices[quad[j] as usize])
                    };
                    if d(0, 2) <= d(1, 3) {
                        triangles.push([quad[0], quad[1], quad[2]]);
                        triangles.push([quad[0], quad[2], quad[3]]);
                    } else {
                        triangles.push([quad[0], quad[1], quad[3]]);
                        triangles.push([quad[1], quad[2], quad[3]]);
                    }
                }
            }
        }
    }
    let offset =
        DVec3::new(field.lo[0] as f64, field.lo[1] as f64, field.lo[2] as f64) - DVec3::ONE;
    let vertices =
        vertices.into_iter().map(|p| grid.origin + (p + offset) * grid.spacing).collect();
    let mut mesh = Mesh::new(vertices, triangles);
    if mesh.signed_volume() < 0.0 {
        mesh.flip_winding();
    }
    mesh
}

/// Collapse edges by quadric error until at most `target_faces` triangles remain; the kept
/// vertices move to their quadric-optimal positions, so curved surfaces are not left
/// inscribed (and short of volume) as plain vertex-dropping would leave them.
pub(crate) fn simplify(mesh: Mesh, target_faces: usize) -> Mesh {
    if mesh.face_count() <= target_faces {
        return mesh;
    }
    let mut positions: Vec<[f32; 3]> =
        mesh.vertices.iter().map(|v| [v.x as f32, v.y as f32, v.z as f32]).collect();
    let mut indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    // An error bound of 1 (relative to the mesh extent) lets the face budget decide.
    let kept = meshopt::simplify_with_update(
        &mut indices,
        &mut positions,
        &mut [],
        &[],
        0,
        None,
        target_faces * 3,
        1.0,
        meshopt::SimplifyOptions::None,
        None,
    );
    let triangles = indices[..kept].chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    let vertices = positions
        .iter()
        .map(|p| DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
        .collect();
    Mesh::new(vertices, remove_fins(triangles)).compacted()
}

/// Drop pairs of triangles on the same three vertices with opposite windings.
///
/// Where edge collapse squeezes a thin wall, meshoptimizer can leave such a zero-volume
/// "fin" pair; each of its edges is then shared by four triangles. Removing both restores
/// the two-triangles-per-edge structure and changes no volume.
fn remove_fins(triangles: Vec<[u32; 3]>) -> Vec<[u32; 3]> {
    use std::collections::HashMap;
    // Key: sorted vertices; value: the net orientation (+1 even permutation, -1 odd).
    let key = |t: &[u32; 3]| {
        let mut k = *t;
        k.sort_unstable();
        // Rotating a triangle keeps its orientation; compare against the sorted order.
        let even = [[k[0], k[1], k[2]], [k[1], k[2], k[0]], [k[2], k[0], k[1]]].contains(t);
        (k, if even { 1i32 } else { -1 })
    };
    let mut net: HashMap<[u32; 3], (i32, u32)> = HashMap::with_capacity(triangles.len());
    for t in &triangles {
        let (k, o) = key(t);
        let e = net.entry(k).or_default();
        e.0 += o;
        e.1 += 1;
    }
    triangles
        .into_iter()
        .filter(|t| {
            let (k, _) = key(t);
            net.get(&k).is_some_and(|&(sum, count)| !(count > 1 && sum == 0))
        })
        .collect()
}
