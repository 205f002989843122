//! Watertight primitive meshes centred at the origin, with their exact volumes and their
//! convex pieces for colliders.
//!
//! Every round primitive is a surface of revolution about Z built by one routine,
//! [`revolve`], so that they all share the same watertightness and winding guarantees.

use std::f64::consts::PI;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::mesh::Mesh;

/// Steps around a circle of the round primitives' collision pieces: a 16-gon's sides lie
/// within 2 % of the radius of the circle (0.3 mm on a 16 mm spout), and a tube is 16
/// wedges.
pub const COLLISION_SEGMENTS: usize = 16;

/// A primitive solid, centred at the origin; round ones have their axis along Z.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Primitive {
    /// A box with full side lengths.
    Cube {
        size: [f64; 3],
    },
    Ball {
        radius: f64,
    },
    Cylinder {
        radius: f64,
        height: f64,
    },
    /// A torus in the XY plane: `radius` to the centre of the tube, `thickness` its diameter.
    Ring {
        radius: f64,
        thickness: f64,
    },
    /// A hollow cylinder.
    Tube {
        outer_radius: f64,
        length: f64,
        thickness: f64,
    },
    /// A truncated cone (frustum); its bounding box is centred at the origin.
    Cone {
        bottom_radius: f64,
        top_radius: f64,
        height: f64,
    },
}

impl Primitive {
    /// The exact volume of the ideal solid.
    pub fn volume(&self) -> f64 {
        match *self {
            Primitive::Cube { size: [x, y, z] } => x * y * z,
            Primitive::Ball { radius } => 4.0 / 3.0 * PI * radius.powi(3),
            Primitive::Cylinder { radius, height } => PI * radius * radius * height,
            Primitive::Ring { radius, thickness } => {
                let r = thickness / 2.0;
                2.0 * PI * PI * radius * r * r
            }
            Primitive::Tube { outer_radius, length, thickness } => {
                let inner = outer_radius - thickness;
                PI * (outer_radius * outer_radius - inner * inner) * length
            }
            Primitive::Cone { bottom_radius: a, top_radius: b, height } => {
                PI * height / 3.0 * (a * a + a * b + b * b)
            }
        }
    }

    /// Meshes whose convex hulls are the solid's exact convex pieces at `segments` steps
    /// around a circle: the coarse mesh itself for the convex primitives (the caller hulls it
    /// where it ends up), a tube's wedges (its cylinder less its bore); `None` for a ring,
    /// which only a decomposition can follow.
    pub fn convex_pieces(&self, segments: usize) -> Option<Vec<Mesh>> {
        match *self {
            Primitive::Cube { .. }
            | Primitive::Ball { .. }
            | Primitive::Cylinder { .. }
            | Primitive::Cone { .. } => Some(vec![self.mesh(segments)]),
            Primitive::Tube { outer_radius, length, thickness } => {
                let outer = Primitive::Cylinder { radius: outer_radius, height: length };
                let bore =
                    Primitive::Cylinder { radius: outer_radius - thickness, height: 2.0 * length };
                Some(crate::decompose::subtract_convex(&outer.mesh(segments), &bore.mesh(segments)))
            }
            Primitive::Ring { .. } => None,
        }
    }

    /// A closed, outward-wound triangle mesh; `segments` is the number of steps around a
    /// circle (at least 8).
    pub fn mesh(&self, segments: usize) -> Mesh {
        let n = segments.max(8);
        let half_circle = (n / 2).max(4);
        match *self {
            Primitive::Cube { size } => cube(DVec3::from(size) * 0.5),
            Primitive::Ball { radius } => {
                let profile = (0..=half_circle)
                    .map(|i| {
                        let phi = PI * i as f64 / half_circle as f64;
                        // Exact zeros at the ends make single pole vertices.
                        let r = if i == 0 || i == half_circle { 0.0 } else { radius * phi.sin() };
                        (r, -radius * phi.cos())
                    })
                    .collect::<Vec<_>>();
                revolve(&profile, n)
            }
            Primitive::Cylinder { radius, height } => {
                let h = height / 2.0;
                revolve(&[(0.0, -h), (radius, -h), (radius, h), (0.0, h)], n)
            }
            Primitive::Ring { radius, thickness } => {
                let r = thickness / 2.0;
                let profile = (0..half_circle)
                    .map(|i| {
                        let phi = -PI + 2.0 * PI * i as f64 / half_circle as f64;
                        (radius + r * phi.cos(), r * phi.sin())
                    })
                    .collect::<Vec<_>>();
                revolve(&profile, n)
            }
            Primitive::Tube { outer_radius, length, thickness } => {
                let (h, inner) = (length / 2.0, outer_radius - thickness);
                revolve(&[(inner, -h), (outer_radius, -h), (outer_radius, h), (inner, h)], n)
            }
            Primitive::Cone { bottom_radius, top_radius, height } => {
                let h = height / 2.0;
                revolve(&[(0.0, -h), (bottom_radius, -h), (top_radius, h), (0.0, h)], n)
            }
        }
    }
}

fn cube(half: DVec3) -> Mesh {
    let vertices = (0..8)
        .map(|i| {
            DVec3::new(
                if i & 1 == 0 { -half.x } else { half.x },
                if i & 2 == 0 { -half.y } else { half.y },
                if i & 4 == 0 { -half.z } else { half.z },
            )
        })
        .collect();
    // Two outward triangles per face, corners indexed by bit (x, y, z).
    let triangles = vec![
        [0, 2, 3],
        [0, 3, 1], // -z
        [4, 5, 7],
        [4, 7, 6], // +z
        [0, 1, 5],
        [0, 5, 4], // -y
        [2, 6, 7],
        [2, 7, 3], // +y
        [0, 4, 6],
        [0, 6, 2], // -x
        [1, 3, 7],
        [1, 7, 5], // +x
    ];
    Mesh::new(vertices, triangles)
}

/// Revolve a closed profile polygon in the (r, z) half-plane about Z in `n` steps.
///
/// The profile must run counter-clockwise with r to the right and z up (the solid on its
/// left); points with r = 0 become single pole vertices, so edges along the axis vanish.
pub fn revolve(profile: &[(f64, f64)], n: usize) -> Mesh {
    let mut vertices = Vec::new();
    // For each profile point: the index of its first vertex and whether it is a pole.
    let mut rings = Vec::with_capacity(profile.len());
    for &(r, z) in profile {
        let start = vertices.len() as u32;
        if r <= 0.0 {
            vertices.push(DVec3::new(0.0, 0.0, z));
            rings.push((start, true));
        } else {
            vertices.extend((0..n).map(|j| {
                let theta = 2.0 * PI * j as f64 / n as f64;
                DVec3::new(r * theta.cos(), r * theta.sin(), z)
            }));
            rings.push((start, false));
        }
    }
    let at = |k: usize, j: usize| {
        let (start, pole) = rings[k];
        if pole { start } else { start + (j % n) as u32 }
    };
    let mut triangles = Vec::new();
    for k in 0..profile.len() {
        let k1 = (k + 1) % profile.len();
        for j in 0..n {
            let (a, b, c, d) = (at(k, j), at(k, j + 1), at(k1, j + 1), at(k1, j));
            for t in [[a, b, c], [a, c, d]] {
                if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                    triangles.push(t);
                }
            }
        }
    }
    Mesh::new(vertices, triangles)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::topology;

    fn all() -> Vec<Primitive> {
        vec![
            Primitive::Cube { size: [0.1, 0.2, 0.3] },
            Primitive::Ball { radius: 0.05 },
            Primitive::Cylinder { radius: 0.02, height: 0.15 },
            Primitive::Ring { radius: 0.05, thickness: 0.01 },
            Primitive::Tube { outer_radius: 0.03, length: 0.1, thickness: 0.004 },
            Primitive::Cone { bottom_radius: 0.01, top_radius: 0.05, height: 0.06 },
        ]
    }

    #[test]
    fn primitives_are_closed_outward_and_near_their_exact_volume() {
        for p in all() {
            let mesh = p.mesh(128);
            let topo = topology(&mesh);
            assert!(topo.watertight && topo.manifold, "{p:?}: {topo:?}");
            assert_eq!(topo.components, 1, "{p:?}");
            let (v, exact) = (mesh.signed_volume(), p.volume());
            assert!(v > 0.0, "{p:?} is wound inward");
            assert!((v - exact).abs() / exact < 0.005, "{p:?}: mesh {v} vs exact {exact}");
        }
    }

    #[test]
    fn primitives_are_centred() {
        for p in all() {
            let c = p.mesh(64).position();
            assert!(c.length() < 1e-12, "{p:?} centred at {c}");
        }
    }
}
