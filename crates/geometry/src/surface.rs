//! Field to triangle mesh: surface nets with exact edge crossings and sharp features, then
//! quadric-error simplification to a face budget (meshoptimizer).
//!
//! Surface nets puts one vertex in every cell the surface passes through and joins the four
//! cells around every lattice edge with a sign change by a quad. Each edge reads the
//! distance channel of its own axis, which holds the exact ray crossing. Where the surface
//! is smooth within a cell the vertex is the mean of the crossings; where the crossings'
//! surface normals disagree (an edge or corner of the tool) the vertex goes where the
//! crossings' tangent planes meet, as in dual contouring, so sharp edges stay sharp.

use glam::{DMat3, DVec3};

use crate::grid::{Field, Grid, NO_NORMAL, OUTSIDE};

/// Crossing normals closer than this (cosine) count as one smooth surface.
const SMOOTH_COS: f64 = 0.9;
/// Pull of the cell's mean crossing point on a sharp vertex, for directions no plane fixes.
const MEAN_PULL: f64 = 0.05;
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
    let mut inside = vec![false; n[0] * n[1] * n[2]];
    for z in 0..field.dims[2] {
        for y in 0..field.dims[1] {
            let src = field.dims[0] * (y + field.dims[1] * z);
            let dst = 1 + stride[1] * (y + 1) + stride[2] * (z + 1);
            let row = &field.values[src..src + field.dims[0]];
            for (d, s) in inside[dst..dst + field.dims[0]].iter_mut().zip(row) {
                *d = s.is_inside();
            }
        }
    }
    // A padded index back to the field's sample, or OUTSIDE on the padding.
    let sample = |i: usize| {
        let (x, y, z) = (i % n[0], (i / n[0]) % n[1], i / (n[0] * n[1]));
        let d = field.dims;
        if x == 0 || y == 0 || z == 0 || x > d[0] || y > d[1] || z > d[2] {
            OUTSIDE
        } else {
            field.values[(x - 1) + d[0] * ((y - 1) + d[1] * (z - 1))]
        }
    };

    // Whether each row of samples along X, by its (y, z), holds any inside the solid (none
    // is inside all along: the padding ends every row outside). A cell or an edge whose
    // rows hold none has no surface, so most of a tool's box is passed over a row at a
    // time; the rows left are walked as before, in the same order, to the same vertices and
    // triangles.
    let occupied: Vec<bool> = inside.chunks_exact(n[0]).map(|row| row.contains(&true)).collect();
    let empty = |rows: &[(usize, usize)]| rows.iter().all(|&(y, z)| !occupied[y + n[1] * z]);

    // Cells are indexed like their lowest corner sample.
    let mut cell_vertex = vec![u32::MAX; inside.len()];
    let mut vertices = Vec::new();
    let corner = |k: usize| [k & 1, (k >> 1) & 1, (k >> 2) & 1];
    for z in 0..n[2] - 1 {
        for y in 0..n[1] - 1 {
            if empty(&[(y, z), (y + 1, z), (y, z + 1), (y + 1, z + 1)]) {
                continue;
            }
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
                let mut crossings: [(DVec3, Option<DVec3>); 12] = [(DVec3::ZERO, None); 12];
                let mut count = 0;
                for k in 0..8 {
                    for a in 0..3 {
                        if k & (1 << a) != 0 {
                            continue;
                        }
                        let (i, j) = (at(k), at(k | (1 << a)));
                        if inside[i] == inside[j] {
                            continue;
                        }
                        let (si, sj) = (sample(i), sample(j));
                        let (vi, vj) = (f64::from(si.d[a]), f64::from(sj.d[a]));
                        let t = (vi / (vi - vj)).clamp(0.0, 1.0);
                        let c = corner(k);
                        let mut p = DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64);
                        p[a] += t;
                        // The nearer end's crossing is the one on this edge.
                        let id = if vi.abs() <= vj.abs() { si.id[a] } else { sj.id[a] };
                        let normal = (id != NO_NORMAL).then(|| {
                            let n = field.normals[id as usize];
                            DVec3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]))
                        });
                        crossings[count] = (p, normal);
                        count += 1;
                    }
                }
                cell_vertex[base] = vertices.len() as u32;
                vertices.push(
                    DVec3::new(x as f64, y as f64, z as f64) + cell_point(&crossings[..count]),
                );
            }
        }
    }

    let mut triangles = Vec::with_capacity(vertices.len() * 2);
    for z in 1..n[2] - 1 {
        for y in 1..n[1] - 1 {
            if empty(&[(y, z), (y + 1, z), (y, z + 1)]) {
                continue;
            }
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

/// The vertex of one cell, in the cell's own coordinates (0..1 per axis), from its edge
/// crossings and their surface normals.
fn cell_point(crossings: &[(DVec3, Option<DVec3>)]) -> DVec3 {
    let mean = crossings.iter().map(|c| c.0).sum::<DVec3>() / crossings.len() as f64;
    let normals: Vec<DVec3> =
        crossings.iter().filter_map(|c| c.1).filter(|n| n.length_squared() > 0.5).collect();
    let sharp = normals
        .iter()
        .enumerate()
        .any(|(i, a)| normals[i + 1..].iter().any(|b| a.dot(*b).abs() < SMOOTH_COS));
    if !sharp {
        return mean;
    }
    // Least squares over the tangent planes n . (x - p) = 0, pulled weakly towards the mean
    // so that directions along an edge (where no plane constrains x) stay put.
    let mut ata = DMat3::from_diagonal(DVec3::splat(MEAN_PULL));
    let mut atb = mean * MEAN_PULL;
    for &(p, n) in crossings {
        let Some(n) = n else { continue };
        ata += DMat3::from_cols(n * n.x, n * n.y, n * n.z);
        atb += n * n.dot(p);
    }
    let x = ata.inverse() * atb;
    if x.is_finite() { x.clamp(DVec3::ZERO, DVec3::ONE) } else { mean }
}

/// Collapse edges by quadric error until at most `target_faces` triangles remain.
///
/// The kept vertices move to their quadric-optimal positions, so curved surfaces are not
/// left inscribed (and short of volume). Moving vertices around long slivers can fold a
/// triangle over its neighbour; then the collapse is redone steered towards even triangles,
/// then without moving vertices, and the result with fewest folds is kept.
pub(crate) fn simplify(mesh: Mesh, target_faces: usize) -> Mesh {
    use meshopt::SimplifyOptions as O;
    if mesh.face_count() <= target_faces {
        return mesh;
    }
    let mut best: Option<(usize, Mesh)> = None;
    for (options, move_vertices) in [(O::RegularizeLight, true), (O::None, true), (O::None, false)]
    {
        let candidate = collapse(&mesh, target_faces, move_vertices, options);
        let folds = crate::check::folded_edges(&candidate);
        if best.as_ref().is_none_or(|(f, _)| folds < *f) {
            best = Some((folds, candidate));
        }
        if folds == 0 {
            break;
        }
    }
    best.map_or(mesh, |(_, m)| m)
}

fn collapse(
    mesh: &Mesh,
    target_faces: usize,
    move_vertices: bool,
    options: meshopt::SimplifyOptions,
) -> Mesh {
    let mut positions: Vec<[f32; 3]> =
        mesh.vertices.iter().map(|v| [v.x as f32, v.y as f32, v.z as f32]).collect();
    let mut indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    // An error bound of 1 (relative to the mesh extent) lets the face budget decide.
    let (target, error) = (target_faces * 3, 1.0);
    let kept = if move_vertices {
        meshopt::simplify_with_update(
            &mut indices,
            &mut positions,
            &mut [],
            &[],
            0,
            None,
            target,
            error,
            options,
            None,
        )
    } else {
        let bytes = meshopt::typed_to_bytes(&positions);
        match meshopt::VertexDataAdapter::new(bytes, size_of::<[f32; 3]>(), 0) {
            Ok(adapter) => {
                indices = meshopt::simplify(&indices, &adapter, target, error, options, None);
                indices.len()
            }
            Err(_) => indices.len(),
        }
    };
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
