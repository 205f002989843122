//! The indexed triangle mesh and the paper's editing API on it (move, rescale, rotate_to_align, ...).

use glam::{DMat3, DQuat, DVec3, EulerRot};
use serde::{Deserialize, Serialize};

/// An axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    pub min: DVec3,
    pub max: DVec3,
}

impl Aabb {
    /// The empty box: the identity for [`Aabb::union`].
    pub const EMPTY: Aabb = Aabb { min: DVec3::INFINITY, max: DVec3::NEG_INFINITY };

    pub fn new(min: DVec3, max: DVec3) -> Aabb {
        Aabb { min, max }
    }

    pub fn from_points(points: &[DVec3]) -> Aabb {
        points.iter().fold(Aabb::EMPTY, |b, &p| Aabb { min: b.min.min(p), max: b.max.max(p) })
    }

    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    pub fn union(&self, other: &Aabb) -> Aabb {
        Aabb { min: self.min.min(other.min), max: self.max.max(other.max) }
    }

    pub fn center(&self) -> DVec3 {
        (self.min + self.max) * 0.5
    }

    pub fn extents(&self) -> DVec3 {
        if self.is_empty() { DVec3::ZERO } else { self.max - self.min }
    }

    /// The paper's `(min_x, min_y, min_z, max_x, max_y, max_z)`.
    pub fn to_array(&self) -> [f64; 6] {
        [self.min.x, self.min.y, self.min.z, self.max.x, self.max.y, self.max.z]
    }

    /// The eight corners, for transforming a box conservatively.
    pub fn corners(&self) -> [DVec3; 8] {
        let (a, b) = (self.min, self.max);
        [
            DVec3::new(a.x, a.y, a.z),
            DVec3::new(b.x, a.y, a.z),
            DVec3::new(a.x, b.y, a.z),
            DVec3::new(b.x, b.y, a.z),
            DVec3::new(a.x, a.y, b.z),
            DVec3::new(b.x, a.y, b.z),
            DVec3::new(a.x, b.y, b.z),
            DVec3::new(b.x, b.y, b.z),
        ]
    }
}

/// A rotation from Euler angles in degrees, applied about the fixed X, then Y, then Z axes
/// (extrinsic XYZ, the convention of scipy's `"xyz"` and of the paper's simulator).
pub fn rotation_from_euler_degrees(euler: [f64; 3]) -> DQuat {
    let [x, y, z] = euler.map(f64::to_radians);
    DQuat::from_euler(EulerRot::ZYX, z, y, x)
}

/// An indexed triangle mesh with counter-clockwise (outward) winding.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    pub fn new(vertices: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> Mesh {
        Mesh { vertices, triangles }
    }

    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    pub fn face_count(&self) -> usize {
        self.triangles.len()
    }

    /// The three corners of triangle `t`.
    pub fn triangle(&self, t: usize) -> [DVec3; 3] {
        self.triangles[t].map(|i| self.vertices[i as usize])
    }

    pub fn aabb(&self) -> Aabb {
        Aabb::from_points(&self.vertices)
    }

    /// The paper's `get_position`: the centre of the bounding box.
    pub fn position(&self) -> DVec3 {
        self.aabb().center()
    }

    /// Enclosed volume by the divergence theorem; negative when the winding is inward.
    pub fn signed_volume(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.triangle(t);
                a.dot(b.cross(c))
            })
            .sum::<f64>()
            / 6.0
    }

    /// The paper's `get_volume` for a closed mesh.
    pub fn volume(&self) -> f64 {
        self.signed_volume().abs()
    }

    pub fn surface_area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.triangle(t);
                (b - a).cross(c - a).length() * 0.5
            })
            .sum()
    }

    /// The paper's `move`: translate by `offset`.
    pub fn translated(mut self, offset: DVec3) -> Mesh {
        self.vertices.iter_mut().for_each(|v| *v += offset);
        self
    }

    /// The paper's `rescale`: uniform scale about the origin.
    pub fn rescaled(self, ratio: f64) -> Mesh {
        self.scaled(DVec3::splat(ratio))
    }

    /// Per-axis scale about the origin; a mirroring scale flips the winding back to outward.
    pub fn scaled(mut self, scale: DVec3) -> Mesh {
        self.vertices.iter_mut().for_each(|v| *v *= scale);
        if scale.x * scale.y * scale.z < 0.0 {
            self.flip_winding();
        }
        self
    }

    /// Rotate about the origin.
    pub fn rotated(mut self, rotation: DQuat) -> Mesh {
        self.vertices.iter_mut().for_each(|v| *v = rotation * *v);
        self
    }

    /// The paper's `rotate_to_align`: centre the bounding box at the origin and turn the mesh
    /// by a proper axis permutation so that its longest extent lies along X, then Y, then Z.
    pub fn rotate_to_align(self) -> Mesh {
        let rotation = align_rotation(self.aabb().extents());
        let centre = self.position();
        let mut out = self.translated(-centre);
        out.vertices.iter_mut().for_each(|v| *v = rotation * *v);
        out
    }

    pub fn flip_winding(&mut self) {
        self.triangles.iter_mut().for_each(|t| t.swap(1, 2));
    }

    /// Append another mesh's triangles (a concatenation, not a boolean union).
    pub fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles.extend(other.triangles.iter().map(|t| t.map(|i| i + base)));
    }

    /// Drop degenerate triangles (repeated indices) and vertices no triangle uses.
    pub fn compacted(self) -> Mesh {
        let mut remap = vec![u32::MAX; self.vertices.len()];
        let mut vertices = Vec::new();
        let mut triangles = Vec::with_capacity(self.triangles.len());
        for t in self.triangles {
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                continue;
            }
            triangles.push(t.map(|i| {
                let slot = &mut remap[i as usize];
                if *slot == u32::MAX {
                    *slot = vertices.len() as u32;
                    vertices.push(self.vertices[i as usize]);
                }
                *slot
            }));
        }
        Mesh { vertices, triangles }
    }

    /// Merge vertices closer than `tolerance` (imported STL files repeat every corner).
    pub fn welded(self, tolerance: f64) -> Mesh {
        use std::collections::HashMap;
        let cell = tolerance.max(f64::MIN_POSITIVE);
        let key = |p: DVec3| {
            ((p.x / cell).round() as i64, (p.y / cell).round() as i64, (p.z / cell).round() as i64)
        };
        let mut seen: HashMap<(i64, i64, i64), u32> = HashMap::new();
        let mut vertices = Vec::new();
        let remap: Vec<u32> = self
            .vertices
            .iter()
            .map(|&p| {
                *seen.entry(key(p)).or_insert_with(|| {
                    vertices.push(p);
                    vertices.len() as u32 - 1
                })
            })
            .collect();
        let triangles = self.triangles.iter().map(|t| t.map(|i| remap[i as usize])).collect();
        Mesh { vertices, triangles }.compacted()
    }
}

/// The proper rotation (a signed axis permutation) that sends the largest of `extents` to X,
/// the middle one to Y and the smallest to Z. Ties keep the original axis order.
pub fn align_rotation(extents: DVec3) -> DQuat {
    let e = extents.to_array();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| e[b].total_cmp(&e[a]));
    // Row i of the matrix picks source axis order[i] into target axis i.
    let mut rows = [DVec3::ZERO; 3];
    for (i, &src) in order.iter().enumerate() {
        rows[i][src] = 1.0;
    }
    let mut m = DMat3::from_cols(rows[0], rows[1], rows[2]).transpose();
    if m.determinant() < 0.0 {
        // An odd permutation mirrors; negate the Z row to keep the rotation proper.
        m = DMat3::from_cols(
            m.x_axis * DVec3::new(1.0, 1.0, -1.0),
            m.y_axis * DVec3::new(1.0, 1.0, -1.0),
            m.z_axis * DVec3::new(1.0, 1.0, -1.0),
        );
    }
    DQuat::from_mat3(&m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::Primitive;

    #[test]
    fn rotate_to_align_orders_extents_and_keeps_volume() {
        let m = Primitive::Cube { size: [0.1, 0.3, 0.2] }.mesh(16);
        let volume = m.volume();
        let aligned = m.rotate_to_align();
        let e = aligned.aabb().extents();
        assert!(
            (e.x - 0.3).abs() < 1e-12 && (e.y - 0.2).abs() < 1e-12 && (e.z - 0.1).abs() < 1e-12,
            "{e}"
        );
        assert!(aligned.position().length() < 1e-12);
        // A proper rotation keeps the winding outward.
        assert!((aligned.signed_volume() - volume).abs() < 1e-12);
    }

    #[test]
    fn euler_is_extrinsic_xyz_in_degrees() {
        let r = rotation_from_euler_degrees([90.0, 0.0, 90.0]);
        // X first turns +Y into +Z; the Z turn then leaves +Z alone.
        let v = r * DVec3::Y;
        assert!((v - DVec3::Z).length() < 1e-12, "{v}");
        // +X is untouched by the X turn, then Z turns it to +Y.
        let w = r * DVec3::X;
        assert!((w - DVec3::Y).length() < 1e-12, "{w}");
    }

    #[test]
    fn mirroring_scale_keeps_outward_winding() {
        let m = Primitive::Ball { radius: 0.05 }.mesh(24).scaled(DVec3::new(-1.0, 1.0, 1.0));
        assert!(m.signed_volume() > 0.0);
    }
}
