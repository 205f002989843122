//! Convex decomposition for physics colliders (parry's V-HACD), with a cap on hull count.

use glam::DVec3;
use parry3d::math::Vector;
use parry3d::transformation::vhacd::{VHACD, VHACDParameters};

use crate::mesh::Mesh;

/// Settings for [`convex_decomposition`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecompositionParams {
    /// Voxels along the longest axis used by V-HACD.
    pub resolution: u32,
    /// Largest allowed concavity of a part, relative to the mesh size.
    pub concavity: f32,
    /// At most this many hulls come back.
    pub max_hulls: u32,
}

impl Default for DecompositionParams {
    fn default() -> Self {
        DecompositionParams { resolution: 64, concavity: 0.01, max_hulls: 16 }
    }
}

/// Approximate a closed mesh by at most `params.max_hulls` convex hulls, each a closed mesh.
pub fn convex_decomposition(mesh: &Mesh, params: &DecompositionParams) -> Vec<Mesh> {
    if mesh.is_empty() {
        return Vec::new();
    }
    let points: Vec<Vector> =
        mesh.vertices.iter().map(|v| Vector::new(v.x as f32, v.y as f32, v.z as f32)).collect();
    let vhacd_params = VHACDParameters {
        resolution: params.resolution.max(8),
        concavity: params.concavity,
        max_convex_hulls: params.max_hulls.max(1),
        ..Default::default()
    };
    let decomposition = VHACD::decompose(&vhacd_params, &points, &mesh.triangles, true);
    decomposition
        .compute_exact_convex_hulls(&points, &mesh.triangles)
        .into_iter()
        .take(params.max_hulls.max(1) as usize)
        .filter(|(vertices, triangles)| !vertices.is_empty() && !triangles.is_empty())
        .map(|(vertices, triangles)| {
            let vertices =
                vertices.iter().map(|v| DVec3::new(v.x.into(), v.y.into(), v.z.into())).collect();
            Mesh::new(vertices, triangles)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::topology;
    use crate::primitives::Primitive;

    #[test]
    fn an_l_shape_needs_more_than_one_hull_and_respects_the_cap() {
        let a = Primitive::Cube { size: [0.2, 0.02, 0.02] }.mesh(8);
        let b = Primitive::Cube { size: [0.02, 0.1, 0.02] }
            .mesh(8)
            .translated(DVec3::new(0.09, 0.06, 0.0));
        let l = crate::grid::union(&[a, b], 96, None);
        let hulls = convex_decomposition(&l, &DecompositionParams::default());
        assert!(hulls.len() >= 2, "{} hulls", hulls.len());
        assert!(hulls.len() <= 16);
        for h in &hulls {
            assert!(topology(h).watertight);
        }
        let capped =
            convex_decomposition(&l, &DecompositionParams { max_hulls: 1, ..Default::default() });
        assert_eq!(capped.len(), 1);
    }
}
