//! Rigid colliders as analytic signed distance fields, moving with a velocity, with
//! Coulomb friction at the grid and a projection that keeps particles out.

use glam::{Mat3, Vec3};

/// A shape in world coordinates; distances are negative inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sdf {
    /// The half-space below the plane through `point` with outward `normal`.
    Plane {
        point: Vec3,
        normal: Vec3,
    },
    /// A box with half extents `half`, turned by `rotation` about `centre`.
    Box {
        centre: Vec3,
        half: Vec3,
        rotation: Mat3,
    },
    Sphere {
        centre: Vec3,
        radius: f32,
    },
}

impl Sdf {
    pub fn distance(&self, p: Vec3) -> f32 {
        match *self {
            Sdf::Plane { point, normal } => (p - point).dot(normal),
            Sdf::Box { centre, half, rotation } => {
                let q = (rotation.transpose() * (p - centre)).abs() - half;
                q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
            }
            Sdf::Sphere { centre, radius } => (p - centre).length() - radius,
        }
    }

    /// Outward unit normal, by central differences for the box.
    pub fn normal(&self, p: Vec3) -> Vec3 {
        match *self {
            Sdf::Plane { normal, .. } => normal,
            Sdf::Sphere { centre, .. } => (p - centre).normalize_or(Vec3::Z),
            Sdf::Box { .. } => {
                let h = 1e-4;
                let d = |o: Vec3| self.distance(p + o) - self.distance(p - o);
                Vec3::new(d(Vec3::X * h), d(Vec3::Y * h), d(Vec3::Z * h)).normalize_or(Vec3::Z)
            }
        }
    }

    /// The point torques are taken about: the centre (a plane's reference point).
    pub fn centre(&self) -> Vec3 {
        match *self {
            Sdf::Plane { point, .. } => point,
            Sdf::Box { centre, .. } | Sdf::Sphere { centre, .. } => centre,
        }
    }

    /// Move the shape by `delta`.
    pub fn translated(self, delta: Vec3) -> Sdf {
        match self {
            Sdf::Plane { point, normal } => Sdf::Plane { point: point + delta, normal },
            Sdf::Box { centre, half, rotation } => {
                Sdf::Box { centre: centre + delta, half, rotation }
            }
            Sdf::Sphere { centre, radius } => Sdf::Sphere { centre: centre + delta, radius },
        }
    }
}

/// A collider: its shape, its motion (a moving plate, blade or held tool) and friction. It
/// moves with `velocity` through the substeps of [`crate::MpmWorld::advance`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collider {
    pub sdf: Sdf,
    /// Velocity of the shape's centre, m/s.
    pub velocity: Vec3,
    /// Turning rate about the centre, rad/s (a tool being tipped).
    pub angular_velocity: Vec3,
    pub friction: f32,
}

impl Collider {
    pub fn ground() -> Collider {
        Collider {
            sdf: Sdf::Plane { point: Vec3::ZERO, normal: Vec3::Z },
            velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            friction: 0.5,
        }
    }

    /// The grid boundary condition: inside the collider, no velocity into it relative to
    /// it, and Coulomb friction on the tangential part.
    pub fn project_velocity(&self, pos: Vec3, v: Vec3) -> Vec3 {
        if self.sdf.distance(pos) > 0.0 {
            return v;
        }
        let n = self.sdf.normal(pos);
        let rel = v - self.velocity;
        let vn = rel.dot(n);
        if vn >= 0.0 {
            return v;
        }
        let vt = rel - n * vn;
        let speed = vt.length();
        let vt = if speed <= -self.friction * vn {
            Vec3::ZERO
        } else {
            vt * (1.0 + self.friction * vn / speed)
        };
        self.velocity + vt
    }

    /// A point inside the collider moved to its surface.
    pub fn project_point(&self, x: Vec3) -> Vec3 {
        let d = self.sdf.distance(x);
        if d < 0.0 { x - self.sdf.normal(x) * d } else { x }
    }
}
