//! The rapier world built from a scene: objects, the ground and the arm as a fixed-base
//! multibody whose joints are position motors with the robot's gains and torque limits.

use glam::{DAffine3, DQuat, DVec3};
use rapier3d::prelude::*;
use robot::RobotDescription;

use crate::profile::{Stage, scope};
use crate::scene::{SceneError, SceneSpec, ShapeSpec};

/// Bodies and joints of the simulated arm.
#[derive(Debug, Clone)]
pub struct Arm {
    pub description: RobotDescription,
    pub base: RigidBodyHandle,
    /// Links 1..=n; the last carries the hand.
    pub links: Vec<RigidBodyHandle>,
    pub joints: Vec<MultibodyJointHandle>,
    pub finger_bodies: [RigidBodyHandle; 2],
    pub finger_joints: [MultibodyJointHandle; 2],
}

/// A simulated scene.
pub struct World {
    pub physics: PhysicsWorld,
    pub arm: Option<Arm>,
    pub objects: Vec<(String, RigidBodyHandle)>,
    /// Grip points of the objects that have one, in their own frames.
    pub grips: Vec<(RigidBodyHandle, DVec3)>,
    /// Seconds simulated so far.
    pub time: f64,
    /// When set, every step appends the joint angles and new contacts (rollouts do).
    pub recorder: Option<crate::rollout::Recorder>,
    /// Dough and water; MPM collider i + 1 is the rapier collider `mpm_links[i]` (0 is
    /// the ground).
    pub mpm: Option<mpm::MpmWorld>,
    mpm_links: Vec<MpmLink>,
    mpm_failure: Option<String>,
    /// Seconds since a moving collider last came near the material.
    mpm_quiet: f64,
    dt: f64,
    substeps: usize,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World").field("time", &self.time).field("objects", &self.objects).finish()
    }
}

pub(crate) use robot::parry_pose as to_pose;

pub(crate) fn from_pose(p: &Pose) -> DAffine3 {
    let q = p.rotation;
    DAffine3::from_rotation_translation(
        DQuat::from_xyzw(q.x.into(), q.y.into(), q.z.into(), q.w.into()).normalize(),
        p.translation.as_dvec3(),
    )
}

/// A mesh object's geometry, as the caller's mesh provider hands it over.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMesh {
    /// Its closed surface: what a fixed object collides as, what the material meets.
    pub mesh: geometry::Mesh,
    /// The convex pieces it collides as when it moves, where the caller knows them exactly;
    /// empty: a decomposition of `mesh`.
    pub hulls: Vec<geometry::Mesh>,
}

impl From<geometry::Mesh> for SceneMesh {
    fn from(mesh: geometry::Mesh) -> SceneMesh {
        SceneMesh { mesh, hulls: Vec::new() }
    }
}

/// Where a world's mesh objects come from: their geometry by the name in the scene.
pub type MeshProvider<'a> = dyn Fn(&str) -> Option<SceneMesh> + 'a;

/// A collider for a closed mesh: its exact triangles when fixed, a compound of convex hulls
/// when it moves (the given ones, else parry's V-HACD through `geometry`), since dynamic
/// triangle meshes have no inside and tunnel.
fn mesh_collider(object: &SceneMesh, fixed: bool) -> Result<ColliderBuilder, String> {
    let mesh = &object.mesh;
    if mesh.is_empty() || mesh.vertices.iter().any(|v| !v.is_finite()) {
        return Err("the mesh is empty or not finite".into());
    }
    let points = |vs: &[DVec3]| vs.iter().map(|v| v.as_vec3()).collect::<Vec<_>>();
    if fixed {
        return ColliderBuilder::trimesh(points(&mesh.vertices), mesh.triangles.clone())
            .map_err(|e| e.to_string());
    }
    if object.hulls.iter().any(|h| h.vertices.iter().any(|v| !v.is_finite())) {
        return Err("a convex piece of the mesh is not finite".into());
    }
    let decomposed;
    let hulls: &[geometry::Mesh] = if object.hulls.is_empty() {
        let _hulls = scope(Stage::Hulls);
        decomposed =
            geometry::convex_decomposition_cached(mesh, &geometry::DecompositionParams::default());
        &decomposed
    } else {
        &object.hulls
    };
    let parts: Vec<(Pose, SharedShape)> = hulls
        .iter()
        .filter_map(|h| SharedShape::convex_hull(&points(&h.vertices)).map(|s| (Pose::IDENTITY, s)))
        .collect();
    if parts.is_empty() {
        return Err("the convex decomposition produced no hull".into());
    }
    Ok(ColliderBuilder::compound(parts))
}

/// A rapier collider that is also an MPM collider: its shape in the MPM's terms, in a frame
/// `local` to the rapier collider's.
#[derive(Debug, Clone)]
struct MpmLink {
    collider: ColliderHandle,
    shape: mpm::Shape,
    local: Pose,
}

/// The coarsest spacing a mesh's distance field is sampled at, m. A wall thinner than the
/// spacing can vanish from a sampled field; the thinnest walls here are the funnel's and
/// the scoop's (3 and 4 mm).
const MESH_SDF_SPACING: f32 = 0.0025;

/// The MPM shape of a rapier shape and the frame it is in, relative to the rapier collider;
/// `None` for shapes the material never meets (the ground's half-space) or cannot use.
/// Meshes are sampled at `spacing`; a moving mesh's convex pieces give way to `mesh`, its
/// true surface, when it is known.
fn mpm_shape(
    shape: &dyn Shape,
    spacing: f32,
    mesh: Option<&geometry::Mesh>,
) -> Option<(mpm::Shape, Pose)> {
    if let Some(c) = shape.as_cuboid() {
        return Some((mpm::Shape::Cuboid { half: c.half_extents }, Pose::IDENTITY));
    }
    if let Some(b) = shape.as_ball() {
        return Some((mpm::Shape::Sphere { radius: b.radius }, Pose::IDENTITY));
    }
    if let Some(c) = shape.as_capsule() {
        let (a, b) = (c.segment.a, c.segment.b);
        let axis = (b - a).normalize_or(Vector::Z);
        let frame = Pose::from_parts((a + b) / 2.0, glam::Quat::from_rotation_arc(Vector::Z, axis));
        let half_height = (b - a).length() / 2.0;
        return Some((mpm::Shape::Capsule { radius: c.radius, half_height }, frame));
    }
    if let Some(c) = shape.as_cylinder() {
        // rapier's cylinders stand along Y, the MPM's along Z.
        let frame = Pose::from_parts(
            Vector::ZERO,
            glam::Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2),
        );
        return Some((
            mpm::Shape::Cylinder { radius: c.radius, half_height: c.half_height },
            frame,
        ));
    }
    let (vertices, triangles): (Vec<Vector>, Vec<[u32; 3]>) = if let Some(t) = shape.as_trimesh() {
        (t.vertices().to_vec(), t.indices().to_vec())
    } else if let (Some(_), Some(m)) = (shape.as_compound(), mesh) {
        (m.vertices.iter().map(|v| v.as_vec3()).collect(), m.triangles.clone())
    } else {
        return None;
    };
    let sdf = mpm::MeshSdf::cached(&vertices, &triangles, spacing).ok()?;
    Some((mpm::Shape::Mesh(sdf), Pose::IDENTITY))
}

/// Water for the particle fluid filling the box `lo..hi` on a lattice of `spacing`, as
/// many particles along each axis as fit whole: a particle half a spacing past the box
/// would start inside the wall the box was drawn against, and the push out of it burst
/// the water out of its tank.
fn sph_block(lo: Vec3, hi: Vec3, spacing: f32) -> mpm::ParticleSet {
    let n = ((hi - lo) / spacing + 1e-3).floor().max(Vec3::ONE);
    let mut x = Vec::with_capacity((n.x * n.y * n.z) as usize);
    for k in 0..n.z as usize {
        for j in 0..n.y as usize {
            for i in 0..n.x as usize {
                let at = Vec3::new(i as f32, j as f32, k as f32) + 0.5;
                x.push(lo + at * spacing);
            }
        }
    }
    mpm::ParticleSet::sph(x, spacing)
}

/// The fixed point of link `k`'s frame where the next frame's origin sits (modified DH).
fn next_origin(dh: robot::Dh) -> DVec3 {
    DVec3::new(dh.a, -dh.alpha.sin() * dh.d, dh.alpha.cos() * dh.d)
}

/// Material at rest (slower than this, m/s) with no moving collider near it is not
/// stepped: resting dough and still water stay as they are, and the steps while the arm
/// fetches its tool cost nothing. It first gets this long (s) to settle under gravity.
const MPM_REST_SPEED: f32 = 1e-2;
const MPM_SETTLE: f64 = 0.05;
/// Material no moving collider has come near for this long (s), slower than
/// `MPM_SLEEP_SPEED` (m/s), is stopped and put to rest: the slow currents a weakly
/// compressible liquid keeps up in a still container would otherwise be stepped forever.
const MPM_SLEEP_AFTER: f64 = 0.5;
const MPM_SLEEP_SPEED: f32 = 0.2;

/// The closing speed (m/s) that rapier's speculative contacts are kept for.
const PREDICTION_SPEED: f64 = 2.0;

/// How far apart two colliders get speculative contacts, for rapier steps of `dt` seconds:
/// as far as they close in a step at [`PREDICTION_SPEED`], within 2 mm and rapier's
/// default of 2 cm (the length unit is the metre). A speculative contact farther apart than
/// the bodies close in a step never pushes; rapier's default suits metre-sized bodies at
/// 60 Hz, and with millimetre parts at 1 ms it kept every triangle of a bottle's neck within
/// 2 cm of a funnel's spout in the solver: 2,516 contacts, 45 touching.
fn prediction_distance(dt: f64) -> f64 {
    (PREDICTION_SPEED * dt).clamp(2e-3, 2e-2)
}

impl World {
    /// A world with no mesh objects (a scene that names one is refused).
    pub fn new(spec: &SceneSpec) -> Result<World, SceneError> {
        World::with_meshes(spec, &|_| None)
    }

    /// A world whose mesh objects come from `meshes` (by the name in the scene).
    pub fn with_meshes(spec: &SceneSpec, meshes: &MeshProvider) -> Result<World, SceneError> {
        let _stage = scope(Stage::SceneBuild);
        spec.validate()?;
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -9.81);
        physics.integration_parameters.dt = (spec.dt / spec.substeps as f64) as f32;
        // Rapier's contacts are springs whose stiffness scales with the bodies' mass; a
        // 70 N squeeze between 15 g fingers and a light object needs them far stiffer than
        // the default 30 Hz to hold without sinking in, and finer solver substeps to stay
        // stable at that stiffness.
        physics.integration_parameters.contact_softness.natural_frequency =
            spec.contact_frequency as f32;
        physics.integration_parameters.num_solver_iterations = spec.solver_iterations;
        physics.integration_parameters.normalized_prediction_distance =
            prediction_distance(f64::from(physics.integration_parameters.dt)) as f32;
        if spec.ground {
            physics.insert(
                RigidBodyBuilder::fixed(),
                ColliderBuilder::halfspace(rapier3d::na::Unit::new_unchecked(Vector::Z))
                    .friction(0.8),
            );
        }
        let mut objects = Vec::with_capacity(spec.objects.len());
        let mut grips = Vec::new();
        for (i, o) in spec.objects.iter().enumerate() {
            let collider = match o.shape.clone() {
                ShapeSpec::Box { size } => ColliderBuilder::cuboid(
                    size[0] as f32 / 2.0,
                    size[1] as f32 / 2.0,
                    size[2] as f32 / 2.0,
                ),
                ShapeSpec::Cylinder { radius, height } => {
                    // rapier's cylinders stand along Y; scene cylinders along Z.
                    ColliderBuilder::cylinder(height as f32 / 2.0, radius as f32)
                        .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0))
                }
                ShapeSpec::Ball { radius } => ColliderBuilder::ball(radius as f32),
                ShapeSpec::Mesh { mesh } => {
                    let m = meshes(&mesh).ok_or_else(|| SceneError {
                        path: format!("objects[{i}].shape.mesh"),
                        rule: format!("no mesh named '{mesh}' was provided"),
                    })?;
                    mesh_collider(&m, o.fixed).map_err(|rule| SceneError {
                        path: format!("objects[{i}].shape.mesh"),
                        rule,
                    })?
                }
            };
            let pose = to_pose(robot::pose_from_euler_degrees(DVec3::from(o.pos), o.euler));
            let body =
                if o.fixed { RigidBodyBuilder::fixed() } else { RigidBodyBuilder::dynamic() }
                    .pose(pose);
            let collider = collider.friction(o.friction as f32).mass(if o.fixed {
                0.0
            } else {
                o.mass as f32
            });
            let (handle, _) = physics.insert(body, collider);
            objects.push((o.name.clone(), handle));
            if let Some(g) = o.grip {
                grips.push((handle, DVec3::from(g)));
            }
        }
        let arm = match &spec.robot {
            Some(r) => {
                let description = RobotDescription::panda();
                let q0 = r.initial.clone().unwrap_or_else(|| description.rest.clone());
                Some(build_arm(&mut physics, description, &q0, r.fingers))
            }
            None => None,
        };
        let mut world = World {
            physics,
            arm,
            objects,
            grips,
            time: 0.0,
            recorder: None,
            mpm: None,
            mpm_links: Vec::new(),
            mpm_failure: None,
            mpm_quiet: 0.0,
            dt: spec.dt,
            substeps: spec.substeps,
        };
        if let Some(m) = &spec.mpm {
            world.add_mpm(m, spec, meshes);
        }
        Ok(world)
    }

    /// A world with `physics` in place of `like`'s, everything else the same.
    pub(crate) fn from_parts(physics: PhysicsWorld, like: &World) -> World {
        World {
            physics,
            arm: like.arm.clone(),
            objects: like.objects.clone(),
            grips: like.grips.clone(),
            time: like.time,
            // A fork is for trying things out; what happens there is not the rollout's.
            recorder: None,
            mpm: like.mpm.clone(),
            mpm_links: like.mpm_links.clone(),
            mpm_failure: like.mpm_failure.clone(),
            mpm_quiet: like.mpm_quiet,
            dt: like.dt,
            substeps: like.substeps,
        }
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    fn add_mpm(&mut self, m: &crate::scene::MpmSpec, spec: &SceneSpec, meshes: &MeshProvider) {
        use mpm::glam_types::Vec3;
        let v = |p: [f64; 3]| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
        let dx = m.dx as f32;
        let mut world = mpm::MpmWorld::new(mpm::Domain { lo: v(m.lo), hi: v(m.hi), dx });
        for b in &m.bodies {
            let material =
                if b.material == "dough" { mpm::Material::dough() } else { mpm::Material::water() };
            let sph = m.solver == crate::scene::MaterialSolver::Sph;
            let mut set = if sph {
                sph_block(v(b.lo), v(b.hi), dx / b.per_cell as f32)
            } else {
                mpm::ParticleSet::block(material, v(b.lo), v(b.hi), dx, b.per_cell)
            };
            if b.cylinder {
                let (centre, half) = ((v(b.hi) + v(b.lo)) / 2.0, (v(b.hi) - v(b.lo)) / 2.0);
                let inside = |p: &Vec3| {
                    let q = (*p - centre) / half;
                    q.x * q.x + q.y * q.y <= 1.0
                };
                set = mpm::ParticleSet::at(
                    material,
                    set.x.into_iter().filter(inside).collect(),
                    set.volume,
                );
            }
            if sph {
                set = mpm::ParticleSet::sph(set.x, dx / b.per_cell as f32);
            }
            world.sets.push(set);
        }
        world.colliders.push(mpm::Collider::ground());
        // Every rapier collider the material can meet enters the MPM as a collider in its
        // own frame: objects (a moving mesh by its true surface, not its convex pieces),
        // the arm's links, hand and fingers. The ground is the MPM's own plane.
        let mesh_of: Vec<(RigidBodyHandle, Option<geometry::Mesh>)> = self
            .objects
            .iter()
            .zip(&spec.objects)
            .map(|((_, h), o)| match &o.shape {
                ShapeSpec::Mesh { mesh } => (*h, meshes(mesh).map(|m| m.mesh)),
                _ => (*h, None),
            })
            .collect();
        for (handle, collider) in self.physics.colliders.iter() {
            let mesh = collider
                .parent()
                .and_then(|p| mesh_of.iter().find(|(h, _)| *h == p))
                .and_then(|(_, m)| m.as_ref());
            let spacing = (dx / 2.0).min(MESH_SDF_SPACING);
            if let Some((shape, local)) = mpm_shape(collider.shape(), spacing, mesh) {
                self.mpm_links.push(MpmLink { collider: handle, shape, local });
                world.colliders.push(mpm::Collider::ground());
            }
        }
        self.mpm = Some(world);
        self.update_mpm_colliders();
    }

    /// Put each MPM collider where its rapier collider is, moving as its body moves.
    fn update_mpm_colliders(&mut self) {
        let Some(world) = self.mpm.as_mut() else { return };
        for (k, link) in self.mpm_links.iter().enumerate() {
            let collider = &self.physics.colliders[link.collider];
            let pose = collider.position() * link.local;
            let (velocity, angular_velocity) = match collider.parent() {
                Some(b) => {
                    let body = &self.physics.bodies[b];
                    (body.velocity_at_point(pose.translation), body.angvel())
                }
                None => (Vector::ZERO, Vector::ZERO),
            };
            world.colliders[k + 1] = mpm::Collider {
                sdf: mpm::Sdf::at(link.shape.clone(), pose.translation, pose.rotation),
                velocity,
                angular_velocity,
                friction: collider.friction(),
            };
        }
    }

    /// Advance one control step.
    pub fn step(&mut self) {
        if self.mpm.is_some() && self.mpm_failure.is_none() {
            let _stage = scope(Stage::MpmSubsteps);
            self.update_mpm_colliders();
            let dt = self.dt;
            let (links, physics) = (&self.mpm_links, &self.physics);
            let free = |k: usize| {
                k > 0
                    && physics.colliders[links[k - 1].collider]
                        .parent()
                        .is_some_and(|b| physics.bodies[b].is_dynamic())
            };
            let mut resting = false;
            if let Some(world) = self.mpm.as_mut() {
                let disturbed = world.disturbed(&free);
                self.mpm_quiet = if disturbed { 0.0 } else { self.mpm_quiet + dt };
                let speed = world.max_speed();
                resting = world.time >= MPM_SETTLE && !disturbed && speed <= MPM_REST_SPEED;
                if !resting
                    && !disturbed
                    && self.mpm_quiet >= MPM_SLEEP_AFTER
                    && speed <= MPM_SLEEP_SPEED
                {
                    world.halt();
                    resting = true;
                }
            }
            if let Some(world) = self.mpm.as_mut()
                && !resting
            {
                let _ = world.take_impulses();
                match world.advance(dt) {
                    Ok(_) => {
                        // Two-way coupling: what the material pushed onto each collider acts on
                        // its body (fixed bodies ignore it).
                        let impulses = world.take_impulses();
                        for (k, link) in self.mpm_links.iter().enumerate() {
                            let (linear, angular) = impulses[k + 1];
                            let collider = &self.physics.colliders[link.collider];
                            let origin = (collider.position() * link.local).translation;
                            let Some(b) = collider.parent() else { continue };
                            let body = &mut self.physics.bodies[b];
                            if body.is_dynamic() {
                                // The torque came about the collider's origin; the body
                                // turns about its centre of mass.
                                let about_com =
                                    angular + (origin - body.center_of_mass()).cross(linear);
                                body.apply_impulse(linear, true);
                                body.apply_torque_impulse(about_com, true);
                            }
                        }
                    }
                    Err(e) => self.mpm_failure = Some(format!("the MPM material: {e}")),
                }
            }
        }
        {
            let _stage = scope(Stage::RigidSteps);
            for _ in 0..self.substeps {
                self.physics.step();
            }
        }
        self.time += self.dt;
        self.record();
    }

    /// The handle of a named object.
    pub fn object(&self, name: &str) -> Option<RigidBodyHandle> {
        self.objects.iter().find(|(n, _)| n == name).map(|(_, h)| *h)
    }

    pub fn object_pose(&self, name: &str) -> Option<DAffine3> {
        self.object(name).map(|h| from_pose(self.physics.bodies[h].position()))
    }

    /// The first dynamic body whose state is not finite or has left the scene, if any.
    pub fn blown_up(&self) -> Option<String> {
        if let Some(f) = &self.mpm_failure {
            return Some(f.clone());
        }
        for (h, b) in self.physics.bodies.iter() {
            let p = b.translation();
            let bad = !p.is_finite() || !b.linvel().is_finite() || p.length() > 100.0;
            if b.is_dynamic() && bad {
                let name = self
                    .objects
                    .iter()
                    .find(|(_, o)| *o == h)
                    .map_or("a robot link", |(n, _)| n.as_str());
                return Some(name.to_string());
            }
        }
        None
    }

    fn joint_coordinate(&self, handle: MultibodyJointHandle, axis: usize) -> f64 {
        self.physics
            .multibody_joints
            .get(handle)
            .and_then(|(mb, id)| mb.link(id))
            .map_or(f64::NAN, |l| f64::from(l.joint().coords()[axis]))
    }

    /// The arm's joint angles, radians.
    pub fn arm_positions(&self) -> Vec<f64> {
        let Some(arm) = &self.arm else { return Vec::new() };
        arm.joints.iter().map(|&j| self.joint_coordinate(j, 3)).collect()
    }

    /// Each finger's opening, metres.
    pub fn finger_positions(&self) -> [f64; 2] {
        let Some(arm) = &self.arm else { return [f64::NAN; 2] };
        arm.finger_joints.map(|j| self.joint_coordinate(j, 0))
    }

    /// Drive the arm's joints towards `q` with the robot's PD gains and torque limits.
    pub fn set_arm_targets(&mut self, q: &[f64]) {
        let zero = vec![0.0; q.len()];
        self.set_arm_targets_moving(q, &zero);
    }

    /// Drive the joints towards `q` moving at `qdot` (rad/s): the velocity term of the PD
    /// then damps the error, not the motion, so the arm follows a trajectory without lag.
    pub fn set_arm_targets_moving(&mut self, q: &[f64], qdot: &[f64]) {
        let Some(arm) = &self.arm else { return };
        let d = &arm.description;
        for (k, ((&handle, &target), &velocity)) in arm.joints.iter().zip(q).zip(qdot).enumerate() {
            let j = &d.joints[k];
            let target = target.clamp(j.q_min, j.q_max) as f32;
            let (kp, kv) = (d.dynamics.kp[k] as f32, d.dynamics.kv[k] as f32);
            if let Some((mb, id)) = self.physics.multibody_joints.get_mut(handle)
                && let Some(link) = mb.link_mut(id)
            {
                link.joint.data.set_motor(JointAxis::AngX, target, velocity as f32, kp, kv);
            }
        }
        self.physics.wake_up(arm.base, true);
        for &l in &arm.links {
            self.physics.wake_up(l, true);
        }
    }

    /// Drive each finger towards `opening` metres, with at most the hand's finger force.
    pub fn set_finger_targets(&mut self, opening: f64) {
        let travel = self.arm.as_ref().map_or(0.0, |a| a.description.hand.finger_travel);
        self.drive_fingers(opening.clamp(0.0, travel));
    }

    /// Close the fingers on whatever is between them with (nearly) the full finger force: the
    /// target lies far past closed, so the soft position spring saturates at the force limit
    /// whatever the object's width, as a force-controlled gripper does.
    pub fn squeeze_fingers(&mut self) {
        let travel = self.arm.as_ref().map_or(0.0, |a| a.description.hand.finger_travel);
        self.drive_fingers(-5.0 * travel);
    }

    fn drive_fingers(&mut self, target: f64) {
        let Some(arm) = &self.arm else { return };
        let d = &arm.description;
        let target = target as f32;
        for &handle in &arm.finger_joints {
            if let Some((mb, id)) = self.physics.multibody_joints.get_mut(handle)
                && let Some(link) = mb.link_mut(id)
            {
                link.joint.data.set_motor_position(
                    JointAxis::LinX,
                    target,
                    d.dynamics.finger_kp as f32,
                    d.dynamics.finger_kv as f32,
                );
            }
        }
        for b in arm.finger_bodies {
            self.physics.wake_up(b, true);
        }
    }

    /// The TCP's pose from the simulated link poses.
    pub fn tcp_pose(&self) -> Option<DAffine3> {
        let arm = self.arm.as_ref()?;
        let last = from_pose(self.physics.bodies[*arm.links.last()?].position());
        let d = &arm.description;
        Some(
            last * robot::dh_transform(d.flange, 0.0)
                * DAffine3::from_rotation_z(d.hand.yaw_deg.to_radians())
                * DAffine3::from_translation(DVec3::new(0.0, 0.0, d.hand.tcp_offset)),
        )
    }
}

fn build_arm(
    physics: &mut PhysicsWorld,
    description: RobotDescription,
    q0: &[f64],
    opening: f64,
) -> Arm {
    let d = &description;
    let n = d.dof();
    let radius = |k: usize| d.collision.link_radii[k] as f32;
    let frames = d.frames(q0);
    let base_to_first = DVec3::new(0.0, 0.0, d.joints[0].d);
    let (base, _) = physics.insert(
        RigidBodyBuilder::fixed(),
        ColliderBuilder::capsule_from_endpoints(
            DVec3::new(0.0, 0.0, d.collision.base_from).as_vec3(),
            base_to_first.as_vec3(),
            radius(0),
        ),
    );
    // Rapier's revolute and prismatic joints move along their frames' X axis; DH joints turn
    // about Z. This turn maps one onto the other.
    let x_to_z = glam::Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2);
    let mut links = Vec::with_capacity(n);
    let mut joints = Vec::with_capacity(n);
    let mut parent = base;
    for (k, &q) in q0.iter().enumerate().take(n) {
        let next =
            if k + 1 < n { next_origin(d.joints[k + 1].dh()) } else { next_origin(d.flange) };
        let body = RigidBodyBuilder::dynamic().pose(to_pose(frames.links[k])).angular_damping(0.0);
        // Where the next origin coincides with this one (the Panda's shoulder and wrist),
        // the capsule is a ball: a zero-length segment has no direction to build one on.
        let shape = if next.length() < 1e-6 {
            ColliderBuilder::ball(radius(k + 1))
        } else {
            ColliderBuilder::capsule_from_endpoints(Vec3::ZERO, next.as_vec3(), radius(k + 1))
        };
        let collider = shape.mass(d.dynamics.link_masses[k] as f32).friction(1.0);
        let (handle, _) = physics.insert(body, collider);
        let j = &d.joints[k];
        let frame1 = Pose::from_parts(
            Vector::new(j.a as f32, 0.0, 0.0),
            glam::Quat::from_rotation_x(j.alpha as f32) * x_to_z,
        );
        let frame2 = Pose::from_parts(Vector::new(0.0, 0.0, -j.d as f32), x_to_z);
        let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .contacts_enabled(false)
            .local_frame1(frame1)
            .local_frame2(frame2)
            .limits(JointAxis::AngX, [j.q_min as f32, j.q_max as f32])
            .motor_model(JointAxis::AngX, MotorModel::ForceBased)
            .motor_position(
                JointAxis::AngX,
                q as f32,
                d.dynamics.kp[k] as f32,
                d.dynamics.kv[k] as f32,
            )
            .motor_max_force(JointAxis::AngX, j.torque as f32);
        let jh = physics
            .insert_multibody_joint(parent, handle, joint)
            .unwrap_or_else(|| unreachable!("a chain joint"));
        links.push(handle);
        joints.push(jh);
        parent = handle;
    }
    // The hand: capsules on the last link, in the hand frame (flange turned by the yaw).
    let last = parent;
    let hand_in_last =
        robot::dh_transform(d.flange, 0.0) * DAffine3::from_rotation_z(d.hand.yaw_deg.to_radians());
    for c in &d.collision.hand {
        let (a, b) = (
            hand_in_last.transform_point3(DVec3::from(c.a)),
            hand_in_last.transform_point3(DVec3::from(c.b)),
        );
        physics.insert_collider(
            ColliderBuilder::capsule_from_endpoints(a.as_vec3(), b.as_vec3(), c.radius as f32)
                .density(0.0),
            Some(last),
        );
    }
    // Two fingers sliding apart along the hand's Y axis, pads facing each other.
    let mut finger_bodies = Vec::with_capacity(2);
    let mut finger_joints = Vec::with_capacity(2);
    for side in [1.0f32, -1.0] {
        let along = glam::Quat::from_rotation_z(side * std::f32::consts::FRAC_PI_2);
        let origin =
            hand_in_last * DAffine3::from_translation(DVec3::new(0.0, 0.0, d.hand.finger_origin));
        let frame1 =
            Pose::from_parts(origin.translation.as_vec3(), to_pose(origin).rotation * along);
        let world = from_pose(&(to_pose(frames.links[n - 1]) * frame1))
            * DAffine3::from_translation(DVec3::new(opening, 0.0, 0.0));
        let (body, _) = physics.insert(
            RigidBodyBuilder::dynamic().pose(to_pose(world)),
            // In the finger's frame X points away from the other finger; the pad's inner
            // face is at x = 0 and it reaches 55 mm down the hand.
            ColliderBuilder::cuboid(0.005, 0.01, 0.0275)
                .translation(Vector::new(0.005, 0.0, 0.0275))
                .mass(d.dynamics.finger_mass as f32)
                .friction(1.0),
        );
        let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_PRISMATIC_AXES)
            .contacts_enabled(false)
            .local_frame1(frame1)
            .local_frame2(Pose::IDENTITY)
            .limits(JointAxis::LinX, [0.0, d.hand.finger_travel as f32])
            .motor_model(JointAxis::LinX, MotorModel::ForceBased)
            .motor_position(
                JointAxis::LinX,
                opening as f32,
                d.dynamics.finger_kp as f32,
                d.dynamics.finger_kv as f32,
            )
            .motor_max_force(JointAxis::LinX, d.hand.finger_force as f32);
        let jh = physics
            .insert_multibody_joint(last, body, joint)
            .unwrap_or_else(|| unreachable!("a finger joint"));
        finger_bodies.push(body);
        finger_joints.push(jh);
    }
    let arm = Arm {
        description,
        base,
        links,
        joints,
        finger_bodies: [finger_bodies[0], finger_bodies[1]],
        finger_joints: [finger_joints[0], finger_joints[1]],
    };
    set_initial_coordinates(physics, &arm, q0, opening);
    arm
}

/// Put the multibody's generalised coordinates at the starting configuration.
fn set_initial_coordinates(physics: &mut PhysicsWorld, arm: &Arm, q0: &[f64], opening: f64) {
    let Some((mb, _)) = physics.multibody_joints.get_mut(arm.joints[0]) else { return };
    // The links' capsules overlap at every joint by construction; contacts among them would
    // push the arm apart. (Self-collision avoidance is the planner's job.)
    mb.set_self_contacts_enabled(false);
    let mut disp = vec![0.0f32; mb.ndofs()];
    // All joints are one multibody; each link knows its slot in the coordinate vector.
    for link in mb.links() {
        let body = link.rigid_body_handle();
        let value = arm
            .links
            .iter()
            .position(|&l| l == body)
            .map(|k| q0[k])
            .or_else(|| arm.finger_bodies.iter().position(|&f| f == body).map(|_| opening));
        if let Some(v) = value
            && link.joint().ndofs() == 1
        {
            disp[link.assembly_id()] = v as f32;
        }
    }
    mb.apply_displacements(&disp);
    mb.forward_kinematics(&physics.bodies, false);
    mb.update_rigid_bodies(&mut physics.bodies, true);
}
