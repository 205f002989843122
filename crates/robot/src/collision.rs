//! Collision checks of the arm (and what it holds) against a static scene, with parry.

use glam::{DAffine3, DQuat, DVec3};
use parry3d::bounding_volume::BoundingVolume as _;
use parry3d::math::{Pose, Vector};
use parry3d::query::intersection_test;
use parry3d::shape::{Capsule, Shape as _, SharedShape};

use crate::description::RobotDescription;

/// A fixed obstacle: a parry shape at a pose in the robot's base frame.
#[derive(Clone)]
pub struct Obstacle {
    pub name: String,
    pub shape: SharedShape,
    pub pose: DAffine3,
}

impl std::fmt::Debug for Obstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Obstacle").field("name", &self.name).field("pose", &self.pose).finish()
    }
}

/// A shape carried by the hand (a grasped tool or object), at a pose in the TCP frame.
#[derive(Clone)]
pub struct Attached {
    pub shape: SharedShape,
    pub in_tcp: DAffine3,
}

impl std::fmt::Debug for Attached {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Attached").field("in_tcp", &self.in_tcp).finish()
    }
}

/// What the arm must not touch and what it carries.
#[derive(Debug, Clone, Default)]
pub struct CollisionScene {
    pub obstacles: Vec<Obstacle>,
    pub attached: Vec<Attached>,
    /// Closer than this (metres) counts as touching: room for a controller's tracking error.
    pub margin: f64,
}

/// Whether two placed shapes are closer than `margin` (touching when it is zero).
fn near(
    p1: &Pose,
    s1: &dyn parry3d::shape::Shape,
    p2: &Pose,
    s2: &dyn parry3d::shape::Shape,
    margin: f64,
) -> bool {
    if margin <= 0.0 {
        return intersection_test(p1, s1, p2, s2).is_ok_and(|i| i.intersecting);
    }
    parry3d::query::distance(p1, s1, p2, s2).is_ok_and(|d| f64::from(d.distance) < margin)
}

/// A rigid `f64` transform as parry's (and rapier's) `f32` pose.
pub fn pose(t: DAffine3) -> Pose {
    let r = DQuat::from_mat3(&t.matrix3).normalize();
    Pose::from_parts(
        t.translation.as_vec3(),
        glam::Quat::from_xyzw(r.x as f32, r.y as f32, r.z as f32, r.w as f32),
    )
}

fn vector(v: DVec3) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

impl RobotDescription {
    /// The arm's capsules in the base frame for configuration `q` (links, then the hand).
    pub fn capsules(&self, q: &[f64]) -> Vec<Capsule> {
        let f = self.frames(q);
        let model = &self.collision;
        let mut out = Vec::with_capacity(self.joints.len() + 1 + model.hand.len());
        // Frame k's origin and the next one's: base, links 1..=n, then the flange.
        let mut origins = vec![DVec3::new(0.0, 0.0, model.base_from)];
        origins.extend(f.links.iter().map(|l| l.translation));
        origins.push(f.flange.translation);
        for (k, r) in model.link_radii.iter().enumerate() {
            out.push(Capsule::new(vector(origins[k]), vector(origins[k + 1]), *r as f32));
        }
        let hand = f.flange * DAffine3::from_rotation_z(self.hand.yaw_deg.to_radians());
        for c in model.hand.iter().chain(&model.fingers) {
            let (a, b) =
                (hand.transform_point3(DVec3::from(c.a)), hand.transform_point3(DVec3::from(c.b)));
            out.push(Capsule::new(vector(a), vector(b), c.radius as f32));
        }
        out
    }

    /// The first obstacle the arm or its load touches at `q`, if any.
    pub fn collision(&self, q: &[f64], scene: &CollisionScene) -> Option<String> {
        let identity = Pose::IDENTITY;
        let capsules = self.capsules(q);
        let tcp = self.fk(q);
        // Boxes first: shapes whose boxes, one grown by the margin (and a hair for rounding),
        // do not overlap are farther apart than the margin, and the exact test is skipped.
        let grow = scene.margin.max(0.0) as f32 + 1e-4;
        let capsule_boxes: Vec<_> = capsules.iter().map(|c| c.compute_aabb(&identity)).collect();
        let held: Vec<(Pose, _)> = scene
            .attached
            .iter()
            .map(|h| {
                let at = pose(tcp * h.in_tcp);
                (at, h.shape.compute_aabb(&at))
            })
            .collect();
        for o in &scene.obstacles {
            let at = pose(o.pose);
            let reach = o.shape.compute_aabb(&at).loosened(grow);
            // The base (capsule 0) never moves: what it touches no path can change.
            for (c, b) in capsules.iter().zip(&capsule_boxes).skip(1) {
                if b.intersects(&reach) && near(&identity, c, &at, o.shape.as_ref(), scene.margin) {
                    return Some(o.name.clone());
                }
            }
            for (h, (held_at, b)) in scene.attached.iter().zip(&held) {
                if b.intersects(&reach)
                    && near(held_at, h.shape.as_ref(), &at, o.shape.as_ref(), scene.margin)
                {
                    return Some(format!("{} (by the held object)", o.name));
                }
            }
        }
        None
    }
}
