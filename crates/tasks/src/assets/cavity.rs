//! The inside of a container, as metrics read it: which points are in it and how much it holds.

use std::f64::consts::PI;

use geometry::Aabb;
use glam::DVec3;
use serde::Serialize;

/// A container's cavity in the asset's frame, from its inner floor up to its mouth.
///
/// Built by the asset functions, never parsed: the dimensions are the serialised form.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Cavity {
    /// A solid of revolution about Z: `(z, radius)` points with z strictly increasing, the
    /// radius linear in z between them (a cylinder is two points, a bottle four).
    Revolved { profile: Vec<[f64; 2]> },
    /// An axis-aligned box (the tank's inside).
    Box { min: DVec3, max: DVec3 },
}

impl Cavity {
    pub fn contains(&self, p: DVec3) -> bool {
        self.contains_within(p, 0.0)
    }

    /// Whether `p` is inside the cavity grown by `margin`: radially and in height for a
    /// revolved cavity (below its floor the floor's radius holds, above its mouth the
    /// mouth's), along each axis for a box.
    pub fn contains_within(&self, p: DVec3, margin: f64) -> bool {
        match self {
            Cavity::Revolved { profile } => {
                let (Some(first), Some(last)) = (profile.first(), profile.last()) else {
                    return false;
                };
                if p.z < first[0] - margin || p.z > last[0] + margin {
                    return false;
                }
                p.truncate().length() < radius_at(profile, p.z) + margin
            }
            Cavity::Box { min, max } => {
                let m = DVec3::splat(margin);
                p.cmpgt(*min - m).all() && p.cmplt(*max + m).all()
            }
        }
    }

    /// The volume it holds (m^3), exact for its shape (frustum by frustum).
    pub fn volume(&self) -> f64 {
        match self {
            Cavity::Revolved { profile } => profile
                .windows(2)
                .map(|w| {
                    let ([z1, r1], [z2, r2]) = (w[0], w[1]);
                    PI * (z2 - z1) * (r1 * r1 + r1 * r2 + r2 * r2) / 3.0
                })
                .sum(),
            Cavity::Box { min, max } => (*max - *min).max(DVec3::ZERO).element_product(),
        }
    }

    pub fn aabb(&self) -> Aabb {
        match self {
            Cavity::Revolved { profile } => {
                let r = profile.iter().map(|p| p[1]).fold(0.0, f64::max);
                let z0 = profile.first().map_or(0.0, |p| p[0]);
                let z1 = profile.last().map_or(0.0, |p| p[0]);
                Aabb::new(DVec3::new(-r, -r, z0), DVec3::new(r, r, z1))
            }
            Cavity::Box { min, max } => Aabb::new(*min, *max),
        }
    }
}

/// The profile's radius at height `z`, held constant beyond its ends.
fn radius_at(profile: &[[f64; 2]], z: f64) -> f64 {
    let Some(&[z0, r0]) = profile.first() else { return 0.0 };
    if z <= z0 {
        return r0;
    }
    for w in profile.windows(2) {
        let ([z1, r1], [z2, r2]) = (w[0], w[1]);
        if z <= z2 {
            let t = if z2 > z1 { (z - z1) / (z2 - z1) } else { 1.0 };
            return r1 + (r2 - r1) * t;
        }
    }
    profile.last().map_or(0.0, |p| p[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cone_cavity_interpolates_its_radius() {
        let c = Cavity::Revolved { profile: vec![[0.0, 0.1], [1.0, 0.0]] };
        assert!(c.contains(DVec3::new(0.04, 0.0, 0.5)));
        assert!(!c.contains(DVec3::new(0.06, 0.0, 0.5)));
        assert!(!c.contains(DVec3::new(0.0, 0.0, -0.01)));
        assert!(c.contains_within(DVec3::new(0.0, 0.0, -0.01), 0.02));
        let cone = PI * 0.01 / 3.0;
        assert!((c.volume() - cone).abs() < 1e-15);
    }
}
