//! Field to triangle mesh: surface nets (the fast-surface-nets crate), then quadric-error
//! simplification to a face budget (meshoptimizer).

use fast_surface_nets::ndshape::{RuntimeShape, Shape};
use fast_surface_nets::{SurfaceNetsBuffer, surface_nets};
use glam::DVec3;

use crate::grid::{BAND, Field, Grid};
use crate::mesh::Mesh;

/// The closed surface of a field; an empty field gives an empty mesh.
pub(crate) fn extract(grid: &Grid, field: &Field) -> Mesh {
    if field.occupied() == 0 {
        return Mesh::default();
    }
    // One sample of padding on every side, outside the solid, closes the surface where the
    // field's box (or the lattice) ends, and surface nets emits no faces on its max faces.
    let dims = field.dims.map(|d| d + 2);
    let shape = RuntimeShape::<u32, 3>::new(dims.map(|d| d as u32));
    let mut sdf = vec![BAND; dims[0] * dims[1] * dims[2]];
    for z in 0..field.dims[2] {
        for y in 0..field.dims[1] {
            let src = field.dims[0] * (y + field.dims[1] * z);
            let dst = shape.linearize([1, (y + 1) as u32, (z + 1) as u32]) as usize;
            sdf[dst..dst + field.dims[0]].copy_from_slice(&field.values[src..src + field.dims[0]]);
        }
    }
    let mut buffer = SurfaceNetsBuffer::default();
    surface_nets(&sdf, &shape, [0; 3], dims.map(|d| d as u32 - 1), &mut buffer);
    let offset = DVec3::new(field.lo[0] as f64, field.lo[1] as f64, field.lo[2] as f64) - DVec3::ONE;
    let vertices = buffer
        .positions
        .iter()
        .map(|p| grid.origin + (DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) + offset) * grid.spacing)
        .collect();
    let triangles = buffer.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    let mut mesh = Mesh::new(vertices, triangles).compacted();
    if mesh.signed_volume() < 0.0 {
        mesh.flip_winding();
    }
    mesh
}

/// Collapse edges by quadric error until at most `target_faces` triangles remain.
pub(crate) fn simplify(mesh: Mesh, target_faces: usize) -> Mesh {
    if mesh.face_count() <= target_faces {
        return mesh;
    }
    let positions: Vec<[f32; 3]> =
        mesh.vertices.iter().map(|v| [v.x as f32, v.y as f32, v.z as f32]).collect();
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    let Ok(adapter) = meshopt::VertexDataAdapter::new(
        meshopt::typed_to_bytes(&positions),
        size_of::<[f32; 3]>(),
        0,
    ) else {
        return mesh;
    };
    // An error bound of 1 (relative to the mesh extent) lets the face budget decide.
    let simplified =
        meshopt::simplify(&indices, &adapter, target_faces * 3, 1.0, meshopt::SimplifyOptions::None, None);
    let triangles = simplified.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    Mesh::new(mesh.vertices, remove_fins(triangles)).compacted()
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
