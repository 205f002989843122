//! Convex decomposition for physics colliders (parry's V-HACD), with a cap on hull count,
//! and exact convex pieces: a convex solid cut to a box or a half-space, and one convex
//! solid less another (for assets and tools whose pieces are known).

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
    /// Each hull keeps only the vertices needed to hold every vertex V-HACD gave it within
    /// this many metres ([`convex_hull_within`]); 0 keeps them all.
    pub tolerance: f64,
}

impl Default for DecompositionParams {
    fn default() -> Self {
        DecompositionParams { resolution: 64, concavity: 0.01, max_hulls: 16, tolerance: 0.0 }
    }
}

/// Decompositions kept by [`convex_decomposition_cached`], by a hash of the mesh's bits and
/// the parameters: a search rolls out the same task object (a bowl, a mesh tool) a thousand
/// times.
static DECOMPOSITIONS: crate::Memo<u64, Vec<Mesh>> = crate::Memo::new(16);

/// [`convex_decomposition`], reusing one made earlier in this process from the same mesh and
/// parameters (the decomposition is deterministic, so a reused one is the same bits).
pub fn convex_decomposition_cached(
    mesh: &Mesh,
    params: &DecompositionParams,
) -> std::sync::Arc<Vec<Mesh>> {
    use std::hash::{Hash, Hasher};
    let mut h = std::hash::DefaultHasher::new();
    (params.resolution, params.concavity.to_bits(), params.max_hulls, params.tolerance.to_bits())
        .hash(&mut h);
    mesh.vertices.len().hash(&mut h);
    for v in &mesh.vertices {
        v.to_array().map(f64::to_bits).hash(&mut h);
    }
    mesh.triangles.hash(&mut h);
    let made = DECOMPOSITIONS.get_or_try(h.finish(), || {
        Ok::<_, std::convert::Infallible>(convex_decomposition(mesh, params))
    });
    match made {
        Ok(pieces) => pieces,
        Err(never) => match never {},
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
            let vertices: Vec<DVec3> =
                vertices.iter().map(|v| DVec3::new(v.x.into(), v.y.into(), v.z.into())).collect();
            let within = (params.tolerance > 0.0)
                .then(|| convex_hull_within(&vertices, params.tolerance))
                .flatten();
            within.unwrap_or_else(|| Mesh::new(vertices, triangles))
        })
        .collect()
}

/// The convex hull of `points` as a closed mesh; `None` when they span no volume.
pub fn convex_hull(points: &[DVec3]) -> Option<Mesh> {
    let pts: Vec<Vector> = points.iter().map(|p| p.as_vec3()).collect();
    if pts.len() < 4 {
        return None;
    }
    let (vertices, triangles) = parry3d::transformation::try_convex_hull(&pts).ok()?;
    if triangles.len() < 4 {
        return None;
    }
    let vertices = vertices.iter().map(|v| v.as_dvec3()).collect();
    Some(Mesh::new(vertices, triangles))
}

/// A convex hull of `points` with as few vertices as keep every point within `tolerance`
/// of it (by the face planes): the farthest point outside is added until none is farther
/// out than that. A hull straight from a voxelised surface has faces tilted by noise a
/// hundredth of a millimetre deep; parry neither merges such faces nor finds a face
/// among them to rest on, and a 12 cm board of that kind sank 12 mm into the ground and
/// tipped, where its eight-cornered hull lay flat. `None` when the points span no volume.
pub fn convex_hull_within(points: &[DVec3], tolerance: f64) -> Option<Mesh> {
    let first = *points.iter().min_by(|a, b| a.x.total_cmp(&b.x))?;
    let farthest = |score: &dyn Fn(DVec3) -> f64| {
        points.iter().copied().max_by(|a, b| score(*a).total_cmp(&score(*b)))
    };
    let second = farthest(&|p| (p - first).length())?;
    let axis = (second - first).normalize_or_zero();
    let off_line = |p: DVec3| (p - first).reject_from_normalized(axis).length();
    let third = farthest(&off_line)?;
    let normal = axis.cross(third - first).normalize_or_zero();
    let fourth = farthest(&|p| (p - first).dot(normal).abs())?;
    if (fourth - first).dot(normal).abs() <= tolerance || off_line(third) <= tolerance {
        return convex_hull(points);
    }
    let mut kept = vec![first, second, third, fourth];
    loop {
        let hull = convex_hull(&kept)?;
        let planes: Vec<(DVec3, DVec3)> = hull
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| hull.vertices[i as usize]);
                (a, (b - a).cross(c - a).normalize_or_zero())
            })
            .collect();
        let outside =
            |p: DVec3| planes.iter().map(|(a, n)| (p - *a).dot(*n)).fold(f64::MIN, f64::max);
        let Some(worst) = farthest(&outside) else { return Some(hull) };
        if outside(worst) <= tolerance || kept.len() >= points.len() {
            return Some(hull);
        }
        kept.push(worst);
    }
}

/// The part of the convex solid `convex` (a closed convex mesh) inside the box `lo..hi`
/// (a bound may be infinite), exactly: cut one face of the box at a time
/// ([`clip_half_space`]). `None` when nothing of it is in the box.
pub fn clip_convex(convex: &Mesh, lo: DVec3, hi: DVec3) -> Option<Mesh> {
    let mut hull = convex_hull(&convex.vertices)?;
    for axis in 0..3 {
        let normal = DVec3::AXES[axis];
        if hi[axis].is_finite() {
            hull = clip_half_space(&hull, normal, hi[axis])?;
        }
        if lo[axis].is_finite() {
            hull = clip_half_space(&hull, -normal, -lo[axis])?;
        }
    }
    Some(hull)
}

/// The part of the convex hull `hull` where `normal . p <= offset`, exactly: the hull of its
/// vertices on that side and of the points where its edges cross the plane. `None` when
/// nothing of it, or only a sliver with no volume, is on that side.
pub fn clip_half_space(hull: &Mesh, normal: DVec3, offset: f64) -> Option<Mesh> {
    let side = |p: DVec3| normal.dot(p) - offset;
    let mut kept: Vec<DVec3> = hull.vertices.iter().copied().filter(|&p| side(p) <= 0.0).collect();
    if kept.len() == hull.vertices.len() {
        return Some(hull.clone());
    }
    if kept.is_empty() {
        return None;
    }
    for t in &hull.triangles {
        for k in 0..3 {
            let (a, b) = (hull.vertices[t[k] as usize], hull.vertices[t[(k + 1) % 3] as usize]);
            let (sa, sb) = (side(a), side(b));
            if (sa < 0.0 && sb > 0.0) || (sa > 0.0 && sb < 0.0) {
                kept.push(a + (b - a) * (sa / (sa - sb)));
            }
        }
    }
    let clipped = convex_hull(&kept)?;
    (clipped.volume() > MIN_PIECE_VOLUME).then_some(clipped)
}

/// Whether `p` lies in any of `pieces`, each a closed, outward-wound convex hull (on the
/// inner side of, or on, every face plane of one of them): what a collider made of them
/// fills.
pub fn in_convex_pieces(pieces: &[Mesh], p: DVec3) -> bool {
    pieces.iter().any(|h| {
        h.triangles.iter().all(|t| {
            let [a, b, c] = t.map(|i| h.vertices[i as usize]);
            (b - a).cross(c - a).dot(p - a) <= 0.0
        })
    })
}

/// Pieces with less volume than this (a cubic millimetre) are slivers of round-off.
const MIN_PIECE_VOLUME: f64 = 1e-9;

/// The convex solid `base` less the convex solid `minus`, exactly, as convex pieces: for
/// each face plane of `minus` in turn, the part of `base` outside that plane and inside the
/// planes before it. No pieces when `minus` swallows `base`; `base` itself when they do not
/// meet.
pub fn subtract_convex(base: &Mesh, minus: &Mesh) -> Vec<Mesh> {
    let Some(mut rest) = convex_hull(&base.vertices) else { return Vec::new() };
    let Some(cut) = convex_hull(&minus.vertices) else { return vec![rest] };
    let mut planes: Vec<(DVec3, f64)> = Vec::new();
    for t in &cut.triangles {
        let [a, b, c] = t.map(|i| cut.vertices[i as usize]);
        let n = (b - a).cross(c - a);
        if n.length_squared() < 1e-24 {
            continue;
        }
        let n = n.normalize();
        let d = n.dot(a);
        if !planes.iter().any(|&(m, e)| m.dot(n) > 1.0 - 1e-9 && (e - d).abs() < 1e-9) {
            planes.push((n, d));
        }
    }
    // `base` entirely outside one face plane: they do not meet.
    if planes.iter().any(|&(n, d)| rest.vertices.iter().all(|&p| n.dot(p) >= d - 1e-12)) {
        return vec![rest];
    }
    let mut pieces = Vec::new();
    for (n, d) in planes {
        if let Some(outside) = clip_half_space(&rest, -n, -d) {
            pieces.push(outside);
        }
        match clip_half_space(&rest, n, d) {
            Some(inside) => rest = inside,
            None => break,
        }
    }
    pieces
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

    #[test]
    fn a_cube_cut_to_a_box_is_the_boxes_overlap() {
        let cube = Primitive::Cube { size: [0.2, 0.2, 0.2] }.mesh(1);
        let inf = f64::INFINITY;
        let cut =
            clip_convex(&cube, DVec3::new(0.05, -inf, -0.02), DVec3::new(inf, inf, 0.03)).unwrap();
        let aabb = cut.aabb();
        assert!((aabb.min - DVec3::new(0.05, -0.1, -0.02)).length() < 1e-6, "{aabb:?}");
        assert!((aabb.max - DVec3::new(0.1, 0.1, 0.03)).length() < 1e-6, "{aabb:?}");
        let volume = crate::mass_properties(&cut, 1.0).volume;
        assert!((volume - 0.05 * 0.2 * 0.05).abs() < 1e-9, "{volume}");
        assert!(topology(&cut).watertight);
        let outside = clip_convex(&cube, DVec3::splat(0.2), DVec3::splat(inf));
        assert!(outside.is_none());
    }

    #[test]
    fn a_cube_less_a_cylinder_through_it_is_a_square_tube() {
        let cube = Primitive::Cube { size: [0.1, 0.1, 0.1] }.mesh(1);
        let bore = Primitive::Cylinder { radius: 0.03, height: 0.2 }.mesh(32);
        let pieces = subtract_convex(&cube, &bore);
        assert!(pieces.len() >= 32, "{} pieces", pieces.len());
        let volume: f64 = pieces.iter().map(Mesh::volume).sum();
        let expected = 0.1f64.powi(3) - bore.volume() / 2.0;
        assert!((volume - expected).abs() < 1e-8, "{volume} vs {expected}");
        // The wall between bore and faces is filled, the bore is not.
        assert!(in_convex_pieces(&pieces, DVec3::new(0.04, 0.0, 0.0)));
        assert!(in_convex_pieces(&pieces, DVec3::new(0.04, 0.04, 0.04)));
        assert!(!in_convex_pieces(&pieces, DVec3::new(0.0, 0.02, 0.0)));
        assert!(!in_convex_pieces(&pieces, DVec3::new(0.06, 0.0, 0.0)));
        for p in &pieces {
            assert!(topology(p).watertight);
            // No piece reaches into the bore.
            let centre = p.vertices.iter().copied().sum::<DVec3>() / p.vertices.len() as f64;
            assert!(centre.truncate().length() > 0.028, "{centre:?}");
        }
        // Apart, the base comes back whole; swallowed, nothing does.
        let far = bore.translated(DVec3::X);
        assert_eq!(subtract_convex(&cube, &far).len(), 1);
        let big = Primitive::Cube { size: [0.3, 0.3, 0.3] }.mesh(1);
        assert!(subtract_convex(&cube, &big).is_empty());
    }
}
