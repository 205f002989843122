//! Profile helpers the assets share: the exact volume of a revolved polygon, (rounded)
//! rectangle rings, and a loft that closes a stack of rings into a watertight mesh.

use std::f64::consts::{FRAC_PI_2, PI};

use geometry::Mesh;
use glam::DVec3;

/// The volume of revolution about Z of a closed counter-clockwise `(r, z)` polygon, by
/// Green's theorem: the contour integral of `pi r^2 dz`, exact edge by edge.
pub(crate) fn revolved_volume(profile: &[(f64, f64)]) -> f64 {
    let n = profile.len();
    (0..n)
        .map(|i| {
            let ((r1, z1), (r2, z2)) = (profile[i], profile[(i + 1) % n]);
            PI * (z2 - z1) * (r1 * r1 + r1 * r2 + r2 * r2) / 3.0
        })
        .sum()
}

/// A rectangle of half-extents `half` at height `z`, its corners rounded with radius
/// `corner` in `steps` steps (0 steps: sharp corners, one point each), counter-clockwise
/// seen from +Z, starting at the +X+Y corner.
pub(crate) fn rounded_rect(half: (f64, f64), corner: f64, steps: usize, z: f64) -> Vec<DVec3> {
    let (cx, cy) = (half.0 - corner, half.1 - corner);
    let centres = [(cx, cy), (-cx, cy), (-cx, -cy), (cx, -cy)];
    let mut ring = Vec::with_capacity(4 * (steps + 1));
    for (k, (x, y)) in centres.into_iter().enumerate() {
        for i in 0..=steps {
            let fraction = if steps == 0 { 0.0 } else { i as f64 / steps as f64 };
            let angle = FRAC_PI_2 * (k as f64 + fraction);
            let (s, c) = if steps == 0 {
                // A sharp corner is the rectangle's own corner.
                (y.signum(), x.signum())
            } else {
                angle.sin_cos()
            };
            ring.push(DVec3::new(x + corner * c, y + corner * s, z));
        }
    }
    ring
}

/// Joins rings of equal length (each counter-clockwise seen from +Z) in profile order into
/// a closed mesh; the first ring is capped facing down and the last facing up, each by a
/// fan from its centroid, so rings must be convex. The profile runs like `revolve`'s:
/// counter-clockwise in (outward, up) with the solid on its left. Repeated rings are
/// dropped.
pub(crate) fn loft(rings: &[Vec<DVec3>]) -> Mesh {
    let mut kept: Vec<&Vec<DVec3>> = Vec::with_capacity(rings.len());
    for r in rings {
        if kept.last().is_none_or(|last| *last != r) {
            kept.push(r);
        }
    }
    let n = kept.first().map_or(0, |r| r.len());
    let mut vertices: Vec<DVec3> = kept.iter().flat_map(|r| r.iter().copied()).collect();
    let mut triangles = Vec::with_capacity(2 * n * kept.len());
    let at = |k: usize, j: usize| (k * n + j % n) as u32;
    for k in 0..kept.len().saturating_sub(1) {
        for j in 0..n {
            let (a, b, c, d) = (at(k, j), at(k, j + 1), at(k + 1, j + 1), at(k + 1, j));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    for (k, up) in [(0, false), (kept.len().saturating_sub(1), true)] {
        let Some(ring) = kept.get(k) else { continue };
        let centre = vertices.len() as u32;
        vertices.push(ring.iter().copied().sum::<DVec3>() / n as f64);
        for j in 0..n {
            let (a, b) = (at(k, j), at(k, j + 1));
            triangles.push(if up { [centre, a, b] } else { [centre, b, a] });
        }
    }
    Mesh::new(vertices, triangles)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lofted_box_is_closed_and_outward() {
        let rings = [rounded_rect((0.1, 0.2), 0.0, 0, 0.0), rounded_rect((0.1, 0.2), 0.0, 0, 0.3)];
        let m = loft(&rings);
        let t = geometry::topology(&m);
        assert!(t.watertight && t.manifold, "{t:?}");
        assert!((m.signed_volume() - 0.2 * 0.4 * 0.3).abs() < 1e-12, "{}", m.signed_volume());
    }

    #[test]
    fn a_revolved_square_is_a_cylinder() {
        let v = revolved_volume(&[(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (0.0, 2.0)]);
        assert!((v - 2.0 * PI).abs() < 1e-12);
    }
}
