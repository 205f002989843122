//! Rigid colliders as signed distance fields in their body frame (analytic for planes,
//! boxes, spheres, cylinders and capsules, sampled for meshes), placed by a pose that moves
//! with a linear and angular velocity, with Coulomb friction at the grid and a projection
//! that keeps particles out.

use std::sync::Arc;

use glam::{Quat, Vec3};

use crate::mesh_sdf::MeshSdf;

/// A shape in its own frame; distances are negative inside.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// The half-space z <= 0.
    Plane,
    /// A box with half extents `half`, centred on the origin.
    Cuboid {
        half: Vec3,
    },
    Sphere {
        radius: f32,
    },
    /// A cylinder along Z from -half_height to half_height.
    Cylinder {
        radius: f32,
        half_height: f32,
    },
    /// The points within `radius` of the segment along Z from -half_height to half_height.
    Capsule {
        radius: f32,
        half_height: f32,
    },
    /// A closed triangle mesh, sampled on a grid (see [`MeshSdf`]).
    Mesh(Arc<MeshSdf>),
}

impl Shape {
    /// Signed distance and outward unit normal at the local point `p`.
    pub fn query(&self, p: Vec3) -> (f32, Vec3) {
        match self {
            Shape::Plane => (p.z, Vec3::Z),
            Shape::Cuboid { half } => {
                let q = p.abs() - *half;
                let sign = p.signum();
                if q.max_element() > 0.0 {
                    let out = q.max(Vec3::ZERO);
                    let len = out.length();
                    (len, (out * sign) / len)
                } else {
                    // Inside: the nearest face.
                    let axis = if q.x >= q.y && q.x >= q.z {
                        Vec3::X
                    } else if q.y >= q.z {
                        Vec3::Y
                    } else {
                        Vec3::Z
                    };
                    (q.max_element(), axis * sign)
                }
            }
            Shape::Sphere { radius } => (p.length() - radius, p.normalize_or(Vec3::Z)),
            Shape::Cylinder { radius, half_height } => {
                let r = (p.x * p.x + p.y * p.y).sqrt();
                let radial = if r > 0.0 { Vec3::new(p.x / r, p.y / r, 0.0) } else { Vec3::X };
                let axial = Vec3::new(0.0, 0.0, p.z.signum());
                let (dr, dz) = (r - radius, p.z.abs() - half_height);
                if dr > 0.0 && dz > 0.0 {
                    let len = (dr * dr + dz * dz).sqrt();
                    (len, (radial * dr + axial * dz) / len)
                } else if dr > dz {
                    (dr, radial)
                } else {
                    (dz, axial)
                }
            }
            Shape::Capsule { radius, half_height } => {
                let nearest = Vec3::new(0.0, 0.0, p.z.clamp(-half_height, *half_height));
                let d = p - nearest;
                (d.length() - radius, d.normalize_or(Vec3::X))
            }
            Shape::Mesh(sdf) => sdf.query(p),
        }
    }

    /// The signed distance alone at the local point `p`: the same number as `query`'s,
    /// without the normal (most points a collider is asked about are well clear of it).
    pub fn distance(&self, p: Vec3) -> f32 {
        match self {
            Shape::Plane => p.z,
            Shape::Cuboid { half } => {
                let q = p.abs() - *half;
                if q.max_element() > 0.0 { q.max(Vec3::ZERO).length() } else { q.max_element() }
            }
            Shape::Sphere { radius } => p.length() - radius,
            Shape::Cylinder { radius, half_height } => {
                let r = (p.x * p.x + p.y * p.y).sqrt();
                let (dr, dz) = (r - radius, p.z.abs() - half_height);
                if dr > 0.0 && dz > 0.0 { (dr * dr + dz * dz).sqrt() } else { dr.max(dz) }
            }
            Shape::Capsule { radius, half_height } => {
                let nearest = Vec3::new(0.0, 0.0, p.z.clamp(-half_height, *half_height));
                (p - nearest).length() - radius
            }
            Shape::Mesh(sdf) => sdf.distance(p),
        }
    }

    /// The radius of a ball about the origin holding the shape (infinite for the plane):
    /// points farther than this are outside without asking.
    pub fn bound(&self) -> f32 {
        match self {
            Shape::Plane => f32::INFINITY,
            Shape::Cuboid { half } => half.length(),
            Shape::Sphere { radius } => *radius,
            Shape::Cylinder { radius, half_height } => radius.hypot(*half_height),
            Shape::Capsule { radius, half_height } => radius + half_height,
            Shape::Mesh(sdf) => sdf.bound(),
        }
    }
}

/// Sphere-tracing steps [`Collider::clip_path`] takes at most.
const TRACE_STEPS: usize = 12;
/// How close to the surface a traced path counts as meeting it, m.
const TRACE_HIT: f32 = 1e-4;
/// A node at depth d inside a collider is in a thin wall when the point d further back
/// (against its normal) is less than this many times d deep: in a thick solid it is 2 d.
const THIN_WALL_DEPTH: f32 = 1.5;

/// A shape placed in the world.
#[derive(Debug, Clone, PartialEq)]
pub struct Sdf {
    pub shape: Shape,
    pub position: Vec3,
    pub rotation: Quat,
}

impl Sdf {
    /// The half-space below the plane through `point` with outward `normal`.
    pub fn plane(point: Vec3, normal: Vec3) -> Sdf {
        let rotation = Quat::from_rotation_arc(Vec3::Z, normal.normalize_or(Vec3::Z));
        Sdf { shape: Shape::Plane, position: point, rotation }
    }

    pub fn cuboid(centre: Vec3, half: Vec3, rotation: Quat) -> Sdf {
        Sdf { shape: Shape::Cuboid { half }, position: centre, rotation }
    }

    pub fn sphere(centre: Vec3, radius: f32) -> Sdf {
        Sdf { shape: Shape::Sphere { radius }, position: centre, rotation: Quat::IDENTITY }
    }

    pub fn at(shape: Shape, position: Vec3, rotation: Quat) -> Sdf {
        Sdf { shape, position, rotation }
    }

    /// Signed distance and outward unit normal at the world point `p`.
    pub fn query(&self, p: Vec3) -> (f32, Vec3) {
        let local = self.rotation.inverse() * (p - self.position);
        let (d, n) = self.shape.query(local);
        (d, self.rotation * n)
    }

    pub fn distance(&self, p: Vec3) -> f32 {
        self.shape.distance(self.rotation.inverse() * (p - self.position))
    }

    /// True when `p` is farther than `margin` from the shape's bounding ball.
    pub fn surely_beyond(&self, p: Vec3, margin: f32) -> bool {
        (p - self.position).length_squared() > (self.shape.bound() + margin).powi(2)
    }

    /// The point torques are taken about (the frame's origin).
    pub fn centre(&self) -> Vec3 {
        self.position
    }

    /// Move the shape by `delta`.
    pub fn translated(mut self, delta: Vec3) -> Sdf {
        self.position += delta;
        self
    }
}

/// A collider: its shape, its motion (a moving plate, blade or held tool) and friction. It
/// moves on with its velocities through the substeps of [`crate::MpmWorld::advance`].
#[derive(Debug, Clone, PartialEq)]
pub struct Collider {
    pub sdf: Sdf,
    /// Velocity of the frame's origin, m/s.
    pub velocity: Vec3,
    /// Turning rate about the frame's origin, rad/s (a tool being tipped).
    pub angular_velocity: Vec3,
    pub friction: f32,
}

impl Collider {
    /// A fixed collider.
    pub fn fixed(sdf: Sdf, friction: f32) -> Collider {
        Collider { sdf, velocity: Vec3::ZERO, angular_velocity: Vec3::ZERO, friction }
    }

    pub fn ground() -> Collider {
        Collider::fixed(Sdf::plane(Vec3::ZERO, Vec3::Z), 0.5)
    }

    /// Velocity of the collider's material at the world point `p`.
    pub fn velocity_at(&self, p: Vec3) -> Vec3 {
        self.velocity + self.angular_velocity.cross(p - self.sdf.position)
    }

    /// Move the pose on by `dt` seconds: the origin by the velocity, the orientation by
    /// the angular velocity about it.
    pub fn advance(&mut self, dt: f32) {
        self.sdf.position += self.velocity * dt;
        let turn = self.angular_velocity * dt;
        if turn != Vec3::ZERO {
            self.sdf.rotation = (Quat::from_scaled_axis(turn) * self.sdf.rotation).normalize();
        }
    }

    /// The grid boundary condition: inside the collider, no velocity into it relative to
    /// it, and Coulomb friction on the tangential part; inside a thin wall, with
    /// `hold_thin`, the wall's velocity.
    pub fn project_velocity(&self, pos: Vec3, v: Vec3, hold_thin: bool) -> Vec3 {
        if self.sdf.surely_beyond(pos, 0.0) {
            return v;
        }
        if self.sdf.distance(pos) > 0.0 {
            return v;
        }
        let (d, n) = self.sdf.query(pos);
        let wall = self.velocity_at(pos);
        // In a wall too thin for the grid (a cell or less), a node near its middle has the
        // normal of whichever face is nearer, often the far one, and would let the material
        // on this side flow into the wall; particles then pile up against it, stopped by
        // the path clip but not by the grid, and a liquid gains energy until it sprays over
        // the rim. With `hold_thin`, such a node holds the wall's velocity. It is told apart
        // by looking back through it: a thick solid is deeper there, a thin wall is not.
        if hold_thin && self.sdf.distance(pos - n * d.abs()) > THIN_WALL_DEPTH * d {
            return wall;
        }
        let rel = v - wall;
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
        wall + vt
    }

    /// From `hit`, on the surface with outward normal `n`, the rest of a move to `to` less
    /// its part into the surface, pushed out if the surface curves in under it.
    fn slide(&self, hit: Vec3, n: Vec3, to: Vec3) -> Vec3 {
        let rest = to - hit;
        let along = hit + rest - n * rest.dot(n).min(0.0);
        let (d, m) = self.sdf.query(along);
        if d < 0.0 { along - m * d } else { along }
    }

    /// A particle's move from `from` to `to` stopped where it first meets the collider and
    /// slid along the surface there for the rest of the way: where it ends, or `None` if
    /// the path stays outside. A wall thinner than the step is not skipped: wherever the
    /// clearances at the two ends could not cover the step, the path is sphere-traced. A
    /// particle that starts inside (the collider moved onto it) is moved to the nearest
    /// surface.
    pub fn clip_path(&self, from: Vec3, to: Vec3) -> Option<Vec3> {
        let step = (to - from).length();
        if self.sdf.surely_beyond(to, step) {
            return None;
        }
        let d1 = self.sdf.distance(to);
        // The distance is 1-Lipschitz: `from` is at least d1 - step away, and two balls of
        // radii d0 and d1 about the ends cover the path when d0 + d1 >= step.
        if d1 >= step {
            return None;
        }
        // The far end pushed out along its normal, where it ends inside: asked only on the
        // paths that end that way.
        let pushed_out = || (d1 < 0.0).then(|| to - self.sdf.query(to).1 * d1);
        let d0 = self.sdf.distance(from);
        if d0 < 0.0 {
            return pushed_out();
        }
        if d1 >= 0.0 && d0 + d1 >= step {
            return None;
        }
        let dir = (to - from) / step;
        let (mut t, mut d) = (0.0, d0);
        for _ in 0..TRACE_STEPS {
            let mut advance = d;
            if d <= TRACE_HIT {
                let p = from + dir * t;
                let n = self.sdf.query(p).1;
                // Meeting the surface only counts going into it: a particle resting on a
                // floor slides along it and one leaving it goes.
                if dir.dot(n) < 0.0 {
                    return Some(self.slide(p, n, to));
                }
                advance = step / TRACE_STEPS as f32;
            }
            t += advance;
            if t >= step {
                break;
            }
            d = self.sdf.distance(from + dir * t);
        }
        // Grazing the surface without meeting it, or too slow to converge: fall back to
        // pushing the end out.
        pushed_out()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of the distance, to check the analytic normals.
    fn numeric_normal(shape: &Shape, p: Vec3) -> Vec3 {
        let h = 1e-4;
        let d = |o: Vec3| shape.query(p + o).0 - shape.query(p - o).0;
        Vec3::new(d(Vec3::X * h), d(Vec3::Y * h), d(Vec3::Z * h)).normalize()
    }

    #[test]
    fn analytic_distances_and_normals() {
        let cases = [
            (Shape::Cuboid { half: Vec3::new(0.1, 0.2, 0.3) }, Vec3::new(0.3, 0.0, 0.0), 0.2),
            (Shape::Cuboid { half: Vec3::new(0.1, 0.2, 0.3) }, Vec3::new(0.05, 0.0, 0.0), -0.05),
            (Shape::Cuboid { half: Vec3::splat(0.1) }, Vec3::new(0.4, 0.5, 0.1), 0.5),
            (Shape::Sphere { radius: 0.1 }, Vec3::new(0.0, 0.3, 0.0), 0.2),
            (Shape::Cylinder { radius: 0.1, half_height: 0.2 }, Vec3::new(0.0, 0.3, 0.0), 0.2),
            (Shape::Cylinder { radius: 0.1, half_height: 0.2 }, Vec3::new(0.0, 0.0, 0.5), 0.3),
            (Shape::Cylinder { radius: 0.1, half_height: 0.2 }, Vec3::new(0.0, 0.05, 0.1), -0.05),
            (Shape::Cylinder { radius: 0.1, half_height: 0.2 }, Vec3::new(0.4, 0.0, 0.6), 0.5),
            (Shape::Capsule { radius: 0.1, half_height: 0.2 }, Vec3::new(0.0, 0.0, 0.5), 0.2),
            (Shape::Capsule { radius: 0.1, half_height: 0.2 }, Vec3::new(0.3, 0.0, 0.1), 0.2),
        ];
        for (shape, p, expected) in cases {
            let (d, n) = shape.query(p);
            assert!((d - expected).abs() < 1e-5, "{shape:?} at {p}: {d}, expected {expected}");
            let numeric = numeric_normal(&shape, p);
            assert!(n.dot(numeric) > 0.999, "{shape:?} at {p}: normal {n} vs {numeric}");
        }
    }

    #[test]
    fn a_turning_collider_moves_its_surface_with_it() {
        // A bar along X turning about Z at 1 rad/s: after pi/2 s it lies along Y.
        let mut c = Collider {
            sdf: Sdf::cuboid(Vec3::ZERO, Vec3::new(0.2, 0.01, 0.01), Quat::IDENTITY),
            velocity: Vec3::ZERO,
            angular_velocity: Vec3::Z,
            friction: 0.0,
        };
        assert!(
            (c.velocity_at(Vec3::new(0.1, 0.0, 0.0)) - Vec3::new(0.0, 0.1, 0.0)).length() < 1e-6
        );
        for _ in 0..1000 {
            c.advance(std::f32::consts::FRAC_PI_2 / 1000.0);
        }
        assert!(c.sdf.distance(Vec3::new(0.0, 0.15, 0.0)) < 0.0);
        assert!(c.sdf.distance(Vec3::new(0.15, 0.0, 0.0)) > 0.0);
        // The boundary condition uses the wall's own velocity: a node at rest in front of
        // the sweeping bar is pushed along with it.
        let v = c.project_velocity(Vec3::new(-0.005, 0.1, 0.0), Vec3::ZERO, false);
        assert!(v.x < -0.05, "{v}");
    }

    #[test]
    fn a_node_in_a_thin_wall_holds_the_wall_and_one_in_a_thick_solid_slides() {
        // A 1 cm wall across X. A node 1 mm right of its middle is nearer its +X face, so
        // its normal points away from material arriving from -X.
        let wall = Collider::fixed(
            Sdf::cuboid(Vec3::ZERO, Vec3::new(0.005, 0.1, 0.1), Quat::IDENTITY),
            0.2,
        );
        let node = Vec3::new(0.001, 0.0, 0.0);
        let arriving = Vec3::new(1.0, 0.0, 0.3);
        assert_eq!(wall.project_velocity(node, arriving, false), arriving);
        assert_eq!(wall.project_velocity(node, arriving, true), Vec3::ZERO);
        // 5 mm into a 10 cm block, moving into it and along it: the normal part stops and
        // friction takes 0.2 of it from the tangential part.
        let block =
            Collider::fixed(Sdf::cuboid(Vec3::ZERO, Vec3::splat(0.05), Quat::IDENTITY), 0.2);
        let v = block.project_velocity(Vec3::new(0.045, 0.0, 0.0), Vec3::new(-1.0, 0.0, 1.0), true);
        assert!((v - Vec3::new(0.0, 0.0, 0.8)).length() < 1e-6, "{v}");
    }

    #[test]
    fn a_path_does_not_cross_a_wall_thinner_than_its_step() {
        // A 2 mm wall across X at x = 0; steps of 6 mm (0.3 cells of 2 cm).
        let wall = Collider::fixed(
            Sdf::cuboid(Vec3::ZERO, Vec3::new(0.001, 0.1, 0.1), Quat::IDENTITY),
            0.0,
        );
        // Both ends are outside the wall, on either side of it: stopped on the near side.
        let end = wall.clip_path(Vec3::new(-0.003, 0.0, 0.0), Vec3::new(0.003, 0.0, 0.0));
        let end = end.expect("the path crosses the wall");
        assert!(end.x < -0.0009 && end.x > -0.0012, "{end}");
        // Crossing at a slant: stopped at the wall, the move along it kept.
        let end = wall.clip_path(Vec3::new(-0.003, 0.0, 0.0), Vec3::new(0.003, 0.004, 0.0));
        let end = end.expect("the slanted path crosses the wall");
        assert!(end.x < -0.0009 && (end.y - 0.004).abs() < 1e-4, "{end}");
        // Moving away from it, or far from it, nothing changes.
        assert_eq!(wall.clip_path(Vec3::new(-0.0011, 0.0, 0.0), Vec3::new(-0.007, 0.0, 0.0)), None);
        assert_eq!(wall.clip_path(Vec3::new(-0.03, 0.0, 0.0), Vec3::new(-0.024, 0.0, 0.0)), None);
    }

    #[test]
    fn a_particle_on_the_floor_slides_along_it() {
        let floor = Collider::ground();
        // Resting on the floor and moving along it: it goes the whole way.
        let end = floor.clip_path(Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.005, 0.0, 0.0));
        assert!(end.is_none_or(|e| (e - Vec3::new(0.005, 0.0, 0.0)).length() < 1e-6), "{end:?}");
        // Moving down into it at a slant: it ends on the floor, moved along.
        let end = floor.clip_path(Vec3::new(0.0, 0.0, 0.002), Vec3::new(0.004, 0.0, -0.002));
        let end = end.expect("the path enters the floor");
        assert!(end.z.abs() < 1e-4 && (end.x - 0.004).abs() < 1e-4, "{end}");
    }
}
