//! The planner's three actions on a simulated world: `move(pos, euler)`, `grasp(obj, euler)`
//! and `release()`, executed through the arm's joint controllers.
//!
//! Moves solve IK from the current configuration and plan a collision-free joint path
//! (the held object included); straight moves follow the TCP along a line at a set speed.
//! A grasp samples antipodal finger contacts on the object that suit the requested gripper
//! orientation, tries them in copies of the world (approach, close with the finger force
//! limit, lift 0.1 m, check the object came along) and keeps the first that holds, cached
//! per object. The hold is by friction only.

use std::collections::HashMap;

use glam::{DAffine3, DQuat, DVec3};
use rapier3d::prelude::*;
use robot::{Attached, CollisionScene, IkOptions, Obstacle, PlanOptions};

use crate::profile::{Stage, scope};
use crate::world::{World, from_pose};

/// Planned paths keep this far from obstacles, metres: the joint controllers lag the
/// trajectory by up to a centimetre or two at the hand.
const PLANNING_MARGIN: f64 = 0.02;
/// How close planned paths may come to the floor, metres.
const FLOOR_CLEARANCE: f64 = 0.003;
/// A trial grasp of an object farther than this (m) from every MPM material runs without
/// the material (it cannot touch it in a trial's approach, close and 0.1 m lift).
const GRASP_MATERIAL_CLEARANCE: f32 = 0.15;
/// The most a trial grasp may pivot the object between the pads (degrees; a roll about the
/// held handle's own axis aside) and still count as holding it.
const MAX_GRASP_TURN: f64 = 10.0;

/// The angle of what is left of `q` after its twist about the unit `axis` (the swing of
/// a swing-twist decomposition), radians.
fn swing_angle(q: DQuat, axis: DVec3) -> f64 {
    let along = DVec3::new(q.x, q.y, q.z).dot(axis) * axis;
    let twist = DQuat::from_xyzw(along.x, along.y, along.z, q.w);
    if twist.length_squared() < 1e-12 {
        // A half turn about an axis square to `axis`: all swing.
        return q.angle_between(DQuat::IDENTITY);
    }
    (q * twist.normalize().inverse()).angle_between(DQuat::IDENTITY)
}

/// Acceleration of straight TCP moves, m/s^2.
const LINEAR_ACCELERATION: f64 = 2.0;

/// The time at which a trapezoidal profile (acceleration `LINEAR_ACCELERATION`, top speed
/// `speed`) has covered `s` of `total` metres.
fn trapezoid_time(s: f64, total: f64, speed: f64) -> f64 {
    let (a, v) = (LINEAR_ACCELERATION, speed.max(1e-3));
    // Distance to reach top speed; a short move never gets there (a triangle profile).
    let ramp = (v * v / (2.0 * a)).min(total / 2.0);
    let top = (2.0 * a * ramp).sqrt();
    let t_ramp = top / a;
    if s <= ramp {
        (2.0 * s / a).sqrt()
    } else if s <= total - ramp {
        t_ramp + (s - ramp) / top
    } else {
        let cruise = (total - 2.0 * ramp) / top;
        let left = (total - s).max(0.0);
        2.0 * t_ramp + cruise - (2.0 * left / a).sqrt()
    }
}

/// Where a trial grasp at `tcp` starts, 8 cm back along the approach, and where it lifts
/// the object to, 10 cm up.
fn grasp_approach(tcp: DAffine3) -> (DAffine3, DAffine3) {
    let pre = DAffine3 { translation: tcp.translation - tcp.matrix3.z_axis * 0.08, ..tcp };
    let lifted = DAffine3 { translation: tcp.translation + DVec3::Z * 0.1, ..tcp };
    (pre, lifted)
}

/// Times along a path whose pieces each take the longer of their two durations: on the
/// `line`'s own profile and what the `joints` need for them (both cumulative times, one per
/// waypoint). A piece the joints cannot make at the line's pace slows down alone; stretching
/// the whole line by its worst piece made an 8 cm approach through a wrist flip last 8.6 s.
fn paced(line: &[f64], joints: &[f64]) -> Vec<f64> {
    let mut t = 0.0;
    (0..line.len())
        .map(|k| {
            if k > 0 {
                t += (line[k] - line[k - 1]).max(joints[k] - joints[k - 1]);
            }
            t
        })
        .collect()
}

/// An IK request by the exact bits of its target, starting configuration and seed: the
/// IK is deterministic, so the same request has the same answer.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct IkRequest {
    target: [u64; 12],
    start: Vec<u64>,
    seed: u64,
}

impl IkRequest {
    fn new(target: DAffine3, start: &[f64], seed: u64) -> IkRequest {
        IkRequest {
            target: target.to_cols_array().map(f64::to_bits),
            start: start.iter().map(|v| v.to_bits()).collect(),
            seed,
        }
    }
}

/// The most unreachable requests remembered per thread.
const UNREACHABLE_KEPT: usize = 4096;

thread_local! {
    /// Requests the IK found no configuration for, and why, for the robot they were made
    /// of: a search asks the same of it again and again (each trial grasp of a tool out
    /// of reach checks the same approach), and a miss tries every starting configuration,
    /// some 35 ms each.
    static UNREACHABLE: std::cell::RefCell<(Option<robot::RobotDescription>, HashMap<IkRequest, String>)> =
        std::cell::RefCell::new((None, HashMap::new()));
}

/// Why an action did not complete.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActionError {
    #[error("no robot in the scene")]
    NoRobot,
    #[error("no object named '{0}'")]
    UnknownObject(String),
    #[error("the pose cannot be reached: {0}")]
    Unreachable(String),
    #[error("no collision-free path: {0}")]
    NoPath(String),
    #[error("no grasp of '{0}' held when lifted ({1} tried)")]
    NoGrasp(String, usize),
    #[error("the simulation blew up: {0} left the scene")]
    BlownUp(String),
}

/// What the hand holds: the object and where it sits in the TCP frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Held {
    pub object: String,
    pub in_tcp: DAffine3,
    /// Where the plan meant it to sit: as it lay, in the frame of the gripper at its grip
    /// at the grasp's angles.
    pub meant_in_tcp: DAffine3,
    /// Whether the plan's moves are made up for the difference ([`Held::corrected`]).
    pub aligned: bool,
}

impl Held {
    /// The TCP pose that puts the held object where the plan's `target` would have put it
    /// had it sat as meant, but at `target`'s height: the grasp's slip across and its turn
    /// are made up for, and the height is the plan's (the pads stop on a floor or a key's
    /// bow, and a hand lowered to make up for that drives a key into the bank's back).
    pub fn corrected(&self, target: DAffine3) -> DAffine3 {
        let mut corrected = target * self.meant_in_tcp * self.in_tcp.inverse();
        corrected.translation.z = target.translation.z;
        corrected
    }
}

/// Beyond this many metres from the TCP, a held object slows planned moves down.
pub const HELD_REACH: f64 = 0.25;

/// How the actions run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionOptions {
    /// Fraction of the joint velocity limits planned moves use.
    pub speed_scale: f64,
    /// Seconds to let the arm settle after a move.
    pub settle: f64,
    /// Most grasp candidates tried.
    pub grasp_candidates: usize,
    pub seed: u64,
}

impl Default for ActionOptions {
    fn default() -> Self {
        ActionOptions { speed_scale: 0.5, settle: 0.5, grasp_candidates: 12, seed: 0 }
    }
}

/// The robot's side of a rollout: what it holds and the grasps it has found.
#[derive(Debug, Clone, Default)]
pub struct Actor {
    pub options: ActionOptions,
    pub held: Option<Held>,
    /// Per object, the TCP pose in the object's frame of the grasp that held.
    grasps: HashMap<String, DAffine3>,
}

impl Actor {
    pub fn new(options: ActionOptions) -> Actor {
        Actor { options, ..Actor::default() }
    }
}

impl World {
    /// An independent copy of the world, for trying things out.
    pub fn fork(&self) -> World {
        let p = &self.physics;
        let physics = PhysicsWorld {
            gravity: p.gravity,
            integration_parameters: p.integration_parameters,
            // The pipelines hold only scratch space.
            physics_pipeline: PhysicsPipeline::new(),
            collision_pipeline: CollisionPipeline::new(),
            islands: p.islands.clone(),
            broad_phase: p.broad_phase.clone(),
            narrow_phase: p.narrow_phase.clone(),
            bodies: p.bodies.clone(),
            colliders: p.colliders.clone(),
            impulse_joints: p.impulse_joints.clone(),
            multibody_joints: p.multibody_joints.clone(),
            soft_bodies: p.soft_bodies.clone(),
            ccd_solver: p.ccd_solver.clone(),
        };
        World::from_parts(physics, self)
    }

    /// The planning scene: the floor and the fixed objects as obstacles, the free ones too
    /// when `free` (not otherwise: pushing them with the tool is what many plans are for),
    /// and the held object attached to the hand.
    fn collision_scene(&self, held: Option<&Held>, free: bool) -> CollisionScene {
        // The floor is met on purpose (pressing, pushing, grasping low): it gets a clearance
        // of FLOOR_CLEARANCE instead of the full margin, by lowering it.
        let mut obstacles = vec![Obstacle {
            name: "floor".into(),
            shape: SharedShape::cuboid(5.0, 5.0, 0.05),
            pose: DAffine3::from_translation(DVec3::new(
                0.0,
                0.0,
                -0.05 - (PLANNING_MARGIN - FLOOR_CLEARANCE),
            )),
        }];
        let mut attached = Vec::new();
        for (name, handle) in &self.objects {
            let body = &self.physics.bodies[*handle];
            for &c in body.colliders() {
                let collider = &self.physics.colliders[c];
                let pose = from_pose(collider.position());
                if held.is_some_and(|h| &h.object == name) {
                    let object_in_tcp = held.map_or(DAffine3::IDENTITY, |h| h.in_tcp);
                    let collider_in_body = from_pose(body.position()).inverse() * pose;
                    attached.push(Attached {
                        shape: collider.shared_shape().clone(),
                        in_tcp: object_in_tcp * collider_in_body,
                    });
                } else if free || !body.is_dynamic() {
                    obstacles.push(Obstacle {
                        name: name.clone(),
                        shape: collider.shared_shape().clone(),
                        pose,
                    });
                }
            }
        }
        CollisionScene { obstacles, attached, margin: PLANNING_MARGIN }
    }

    fn run_for(&mut self, seconds: f64) -> Result<(), ActionError> {
        let steps = (seconds / self.dt()).ceil() as usize;
        for _ in 0..steps {
            self.step();
        }
        self.check()
    }

    fn check(&self) -> Result<(), ActionError> {
        self.blown_up().map_or(Ok(()), |b| Err(ActionError::BlownUp(b)))
    }

    /// Drive the joints along `trajectory`, then hold its end for `settle` seconds.
    fn follow(&mut self, trajectory: &robot::Trajectory, settle: f64) -> Result<(), ActionError> {
        let steps = ((trajectory.duration() + settle) / self.dt()).ceil() as usize;
        let dt = self.dt();
        for k in 1..=steps {
            let t = k as f64 * dt;
            let q = trajectory.sample(t);
            let ahead = trajectory.sample(t + dt);
            let qdot: Vec<f64> = q.iter().zip(&ahead).map(|(a, b)| (b - a) / dt).collect();
            self.set_arm_targets_moving(&q, &qdot);
            self.step();
        }
        self.check()
    }

    fn description(&self) -> Result<robot::RobotDescription, ActionError> {
        self.arm.as_ref().map(|a| a.description.clone()).ok_or(ActionError::NoRobot)
    }

    fn solve(&self, target: DAffine3, seed_q: &[f64], seed: u64) -> Result<Vec<f64>, ActionError> {
        let _stage = scope(Stage::Planning);
        let arm = self.arm.as_ref().ok_or(ActionError::NoRobot)?;
        let d = &arm.description;
        let request = IkRequest::new(target, seed_q, seed);
        if let Some(why) = UNREACHABLE.with_borrow(|(of, known)| {
            of.as_ref().filter(|o| *o == d).and_then(|_| known.get(&request).cloned())
        }) {
            return Err(ActionError::Unreachable(why));
        }
        d.inverse_kinematics(target, Some(seed_q), &IkOptions { seed, ..IkOptions::default() })
            .map(|s| s.q)
            .map_err(|e| {
                let why = e.to_string();
                UNREACHABLE.with_borrow_mut(|(of, known)| {
                    if of.as_ref() != Some(d) || known.len() >= UNREACHABLE_KEPT {
                        *of = Some(d.clone());
                        known.clear();
                    }
                    known.insert(request, why.clone());
                });
                ActionError::Unreachable(why)
            })
    }

    /// Move the TCP to `target` along a planned collision-free path.
    pub fn move_to_pose(&mut self, actor: &Actor, target: DAffine3) -> Result<(), ActionError> {
        let d = self.description()?;
        let planning = scope(Stage::Planning);
        let q_now = self.arm_positions();
        let q_goal = self.solve(target, &q_now, actor.options.seed)?;
        let options = PlanOptions { seed: actor.options.seed, ..PlanOptions::default() };
        // Around the free objects too where that can be planned, so that passing by does
        // not knock them over; a move that starts or ends against one (a tool put down
        // behind the cube it pushes), or finds no way past them, plans around the fixed
        // ones only.
        let around_free = self.collision_scene(actor.held.as_ref(), true);
        let planned = match d.plan(&q_now, &q_goal, &around_free, &options) {
            Err(
                robot::PlanError::StartInCollision(_)
                | robot::PlanError::GoalInCollision(_)
                | robot::PlanError::NotFound { .. },
            ) => {
                let scene = self.collision_scene(actor.held.as_ref(), false);
                d.plan(&q_now, &q_goal, &scene, &options)
            }
            other => other,
        };
        let path = match planned {
            Ok(p) => p,
            // Starting in contact (a hand resting on what it pushes) cannot be planned out of;
            // a straight joint move is what a controller would do.
            Err(robot::PlanError::StartInCollision(_)) => vec![q_now.clone(), q_goal.clone()],
            Err(e) => return Err(ActionError::NoPath(e.to_string())),
        };
        let trajectory =
            d.time_parametrise(&path, actor.options.speed_scale * self.held_slowdown(actor));
        drop(planning);
        self.follow(&trajectory, actor.options.settle)
    }

    /// How much slower than usual planned moves go with what the hand holds: a long tool's
    /// far end moves as fast as the hand does at most [`HELD_REACH`] from the TCP, so
    /// it is not flung out of the fingers.
    fn held_slowdown(&self, actor: &Actor) -> f64 {
        (HELD_REACH / self.held_reach(actor).max(HELD_REACH)).max(0.2)
    }

    /// How far what the hand holds reaches from the TCP (0 when it holds nothing).
    fn held_reach(&self, actor: &Actor) -> f64 {
        let Some(held) = &actor.held else { return 0.0 };
        let (Some(h), Some(tcp)) = (self.object(&held.object), self.tcp_pose()) else {
            return 0.0;
        };
        self.physics.bodies[h]
            .colliders()
            .iter()
            .map(|&c| {
                let aabb = self.physics.colliders[c].compute_aabb();
                let (lo, hi) = (aabb.mins.as_dvec3(), aabb.maxs.as_dvec3());
                let corner = |k: usize| {
                    DVec3::new(
                        if k & 1 == 0 { lo.x } else { hi.x },
                        if k & 2 == 0 { lo.y } else { hi.y },
                        if k & 4 == 0 { lo.z } else { hi.z },
                    )
                };
                (0..8).map(|k| (corner(k) - tcp.translation).length()).fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    }

    /// Move the TCP along a straight line to `target` at `speed` m/s, keeping its orientation
    /// turning evenly (IK every centimetre, each seeded by the last).
    pub fn move_linear(
        &mut self,
        actor: &Actor,
        target: DAffine3,
        speed: f64,
    ) -> Result<(), ActionError> {
        let d = self.description()?;
        let planning = scope(Stage::Planning);
        let start = self.tcp_pose().ok_or(ActionError::NoRobot)?;
        let lever = self.held_reach(actor).max(0.1);
        let (waypoints, distance) =
            self.line_waypoints(start, target, self.arm_positions(), lever, actor.options.seed)?;
        let pieces = waypoints.len() - 1;
        // A trapezoidal speed profile along the line: accelerate at LINEAR_ACCELERATION up to
        // `speed`, cruise, brake; an instant start would shake loose what the hand holds.
        let times: Vec<f64> = (0..=pieces)
            .map(|k| trapezoid_time(distance * k as f64 / pieces as f64, distance, speed))
            .collect();
        let mut trajectory = robot::Trajectory { times, waypoints };
        // Slow down where the joints could not keep up: each piece takes at least the time
        // a planned move would give it (the share of the joints' velocity limits that moves
        // use), the rest keep the line's speed.
        let limits = d.time_parametrise(&trajectory.waypoints, actor.options.speed_scale);
        trajectory.times = paced(&trajectory.times, &limits.times);
        drop(planning);
        self.follow(&trajectory, actor.options.settle)
    }

    /// The joint configurations of a straight TCP line from `start` (where the arm is at
    /// `q`) to `target`, by IK every centimetre, each seeded by the last, and the line's
    /// length: the TCP's travel or, when it turns more than it travels, that of a point
    /// `lever` metres out (what the hand holds, at least 10 cm): a turn in place takes time
    /// too, and a long tool's end keeps to the line's speed.
    fn line_waypoints(
        &self,
        start: DAffine3,
        target: DAffine3,
        mut q: Vec<f64>,
        lever: f64,
        seed: u64,
    ) -> Result<(Vec<Vec<f64>>, f64), ActionError> {
        let (r0, r1) = (DQuat::from_mat3(&start.matrix3), DQuat::from_mat3(&target.matrix3));
        let distance =
            (target.translation - start.translation).length().max(r0.angle_between(r1) * lever);
        let pieces = ((distance / 0.01).ceil() as usize).max(1);
        let mut waypoints = vec![q.clone()];
        for k in 1..=pieces {
            let s = k as f64 / pieces as f64;
            let pose = DAffine3::from_rotation_translation(
                r0.slerp(r1, s),
                start.translation.lerp(target.translation, s),
            );
            q = self.solve(pose, &q, seed)?;
            waypoints.push(q.clone());
        }
        Ok((waypoints, distance))
    }

    /// Whether the arm can go through a trial grasp at `tcp` at all, by IK alone from where
    /// it is: the approach pose, the line in to the grip and the lift. A trial that cannot
    /// would fail only after stepping the moves before the one it cannot make.
    fn grasp_reachable(&self, actor: &Actor, tcp: DAffine3) -> bool {
        let (pre, lifted) = grasp_approach(tcp);
        let (seed, lever) = (actor.options.seed, self.held_reach(actor).max(0.1));
        let Ok(at_pre) = self.solve(pre, &self.arm_positions(), seed) else { return false };
        let Ok((down, _)) = self.line_waypoints(pre, tcp, at_pre, lever, seed) else {
            return false;
        };
        let at_tcp = down.last().cloned().unwrap_or_default();
        self.line_waypoints(tcp, lifted, at_tcp, lever, seed).is_ok()
    }

    /// Open the fingers and let the world settle.
    pub fn release(&mut self, actor: &mut Actor) -> Result<(), ActionError> {
        self.description()?;
        self.set_finger_targets(0.04);
        actor.held = None;
        self.run_for(0.5)
    }

    /// Grasp `object` with the gripper near orientation `euler` (degrees, extrinsic XYZ).
    pub fn grasp(
        &mut self,
        actor: &mut Actor,
        object: &str,
        euler: [f64; 3],
    ) -> Result<(), ActionError> {
        let handle =
            self.object(object).ok_or_else(|| ActionError::UnknownObject(object.into()))?;
        let object_pose = from_pose(self.physics.bodies[handle].position());
        let meant = robot::pose_from_euler_degrees(self.grip_point(handle), euler);
        let finding = scope(Stage::GraspTrials);
        let candidates: Vec<DAffine3> = match actor.grasps.get(object) {
            Some(in_object) => vec![object_pose * *in_object],
            None => self.grasp_candidates(handle, meant, actor.options.grasp_candidates),
        };
        let tried = candidates.len();
        // Far from the material, a trial need not step it (with water in the scene that is
        // most of a trial's cost); near it, the material may be what holds or drops the object.
        let near_material = self.near_material(handle, GRASP_MATERIAL_CLEARANCE);
        drop(finding);
        // A trial of the whole world (no material left out) is the rollout's own future if
        // it holds: the world would take the same steps to the same bits, so it is kept,
        // with what it recorded, instead of run again.
        let whole = near_material || self.mpm.is_none();
        for tcp in candidates {
            let trying = scope(Stage::GraspTrials);
            if !self.grasp_reachable(actor, tcp) {
                continue;
            }
            let mut trial = if whole { self.fork_recording() } else { self.fork() };
            if !whole {
                trial.mpm = None;
            }
            let held = trial.try_grasp(actor, object, tcp, true).unwrap_or(false);
            drop(trying);
            if held {
                let holds = if whole {
                    self.take_on(trial);
                    true
                } else {
                    // The same steps in the real world, material and all; it holds there
                    // too if the material did not change the outcome.
                    self.try_grasp(actor, object, tcp, false)?
                };
                if holds {
                    let now_tcp = self.tcp_pose().ok_or(ActionError::NoRobot)?;
                    let now_object = self.object_pose(object).ok_or(ActionError::NoRobot)?;
                    actor.grasps.insert(object.to_string(), object_pose.inverse() * tcp);
                    actor.held = Some(Held {
                        object: object.to_string(),
                        in_tcp: now_tcp.inverse() * now_object,
                        meant_in_tcp: meant.inverse() * object_pose,
                        aligned: false,
                    });
                    return Ok(());
                }
            }
        }
        Err(ActionError::NoGrasp(object.into(), tried))
    }

    /// Where a body is taken: its grip (a tool's handle) or its centre of mass, in the world.
    fn grip_point(&self, handle: RigidBodyHandle) -> DVec3 {
        let body = &self.physics.bodies[handle];
        match self.grips.iter().find(|(h, _)| *h == handle) {
            Some((_, g)) => from_pose(body.position()).transform_point3(*g),
            None => body.center_of_mass().as_dvec3(),
        }
    }

    /// Whether any MPM material lies within `clearance` metres of the body's box.
    fn near_material(&self, handle: RigidBodyHandle, clearance: f32) -> bool {
        let Some((lo, hi)) = self.mpm.as_ref().and_then(|m| m.material_bounds()) else {
            return false;
        };
        self.physics.bodies[handle].colliders().iter().any(|&c| {
            let aabb = self.physics.colliders[c].compute_aabb();
            let (a, b) = (aabb.mins - clearance, aabb.maxs + clearance);
            (0..3).all(|k| a[k] <= hi[k] && lo[k] <= b[k])
        })
    }

    /// Approach, close, lift 0.1 m; whether the object came up with the hand, turned by at
    /// most [`MAX_GRASP_TURN`]. In a `trial` (a copy, dropped when the grasp fails), fingers
    /// that closed on nothing end it before the lift: closed, they fail the check after it.
    fn try_grasp(
        &mut self,
        actor: &Actor,
        object: &str,
        tcp: DAffine3,
        trial: bool,
    ) -> Result<bool, ActionError> {
        let approach = tcp.matrix3.z_axis;
        let before =
            self.object_pose(object).ok_or_else(|| ActionError::UnknownObject(object.into()))?;
        self.set_finger_targets(0.04);
        let (pre, lifted) = grasp_approach(tcp);
        self.move_to_pose(actor, pre)?;
        self.move_linear(actor, tcp, 0.1)?;
        self.squeeze_fingers();
        self.run_for(0.5)?;
        if trial && !self.fingers_hold_something() {
            return Ok(false);
        }
        self.move_linear(actor, lifted, 0.1)?;
        let after =
            self.object_pose(object).ok_or_else(|| ActionError::UnknownObject(object.into()))?;
        let hand = self.tcp_pose().ok_or(ActionError::NoRobot)?;
        // Where the fingers closed, carried with the object: it held if that point rose and
        // is still between them (the object's origin may be far from its grip, as on a
        // long tool, which tilts about it).
        let moved = after * before.inverse();
        let held_at = moved.transform_point3(tcp.translation);
        let rose = held_at.z - tcp.translation.z;
        // A grasp that pivoted the object between the pads as the fingers closed or as it
        // came up holds it at an angle the plan does not know about, and loosely. A roll
        // about the axis across the pads' edges (along a handle taken across it) is the
        // object settling to hang under its grip, and does not count.
        let side = tcp.matrix3.y_axis.cross(approach).normalize();
        let turned = swing_angle(DQuat::from_mat3(&moved.matrix3).normalize(), side);
        Ok(rose > 0.07
            && (held_at - hand.translation).length() < 0.03
            && self.fingers_hold_something()
            && turned < MAX_GRASP_TURN.to_radians())
    }

    /// Whether squeezing fingers stopped short of closing: something is between them. The
    /// fingers slide each on its own joint, so an object pushed to one side of the hand
    /// leaves one finger closed and the other stopped on it: the gap between the pads is
    /// what tells (a 12 mm bar held against one pad read as nothing held by that finger).
    fn fingers_hold_something(&self) -> bool {
        let [a, b] = self.finger_positions();
        a + b > 2e-3
    }

    /// TCP poses whose fingers would close on opposite faces of the object: rays along the
    /// closing axis of `base` (the gripper at the object's grip point, at the grasp's
    /// angles) through points around that point, keeping pairs whose surface normals face
    /// each other and whose width fits the hand; nearest the grip point first.
    fn grasp_candidates(
        &self,
        handle: RigidBodyHandle,
        base: DAffine3,
        most: usize,
    ) -> Vec<DAffine3> {
        let Some(arm) = &self.arm else { return Vec::new() };
        let opening = 2.0 * arm.description.hand.finger_travel;
        let body = &self.physics.bodies[handle];
        let com = base.translation;
        let mut out: Vec<(f64, DAffine3)> = Vec::new();
        // How far the object reaches along the approach axis from its centre of mass.
        let reach = body
            .colliders()
            .iter()
            .map(|&c| {
                let aabb = self.physics.colliders[c].compute_aabb();
                (aabb.maxs - aabb.mins).as_dvec3().length() / 2.0
            })
            .fold(0.0, f64::max);
        for yaw in [0.0f64, 180.0, 15.0, -15.0, 165.0, -165.0] {
            let rotation = base.matrix3 * glam::DMat3::from_rotation_z(yaw.to_radians());
            let (close, approach) = (rotation.y_axis, rotation.z_axis);
            let side = close.cross(approach);
            // Every 4 mm along the approach axis, so thin parts are not stepped over.
            let steps = ((2.0 * reach / 0.004).ceil() as usize).clamp(2, 200);
            for k in 0..=steps {
                let depth = reach * (2.0 * k as f64 / steps as f64 - 1.0);
                for lateral in [0.0, 0.01, -0.01] {
                    let c = com + approach * depth + side * lateral;
                    let Some((mut centre, mut width)) = self.antipodal(handle, c, close, opening)
                    else {
                        continue;
                    };
                    // The pads reach 1 cm past the TCP: where that would be below the floor,
                    // grip higher up the object if it is still there to grip.
                    let tip = (centre + approach * 0.01).z;
                    if tip < 0.001 {
                        if approach.z > -0.2 {
                            continue;
                        }
                        let raised = centre - approach * ((0.001 - tip) / -approach.z);
                        let Some((again, w)) = self.antipodal(handle, raised, close, opening)
                        else {
                            continue;
                        };
                        (centre, width) = (again, w);
                    }
                    if !self.pads_clear(handle, centre, close, approach, width) {
                        continue;
                    }
                    let score = (centre - com).length() + 0.001 * yaw.abs();
                    out.push((score, DAffine3::from_mat3_translation(rotation, centre)));
                }
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out.into_iter().take(most).map(|(_, p)| p).collect()
    }

    /// Finger contacts on opposite faces through `c` along `close`: the grasp centre and the
    /// width between them, when the faces look at each other and the width fits the hand.
    fn antipodal(
        &self,
        handle: RigidBodyHandle,
        c: DVec3,
        close: DVec3,
        opening: f64,
    ) -> Option<(DVec3, f64)> {
        let (p1, n1) = self.cast_on(handle, c + close * 0.2, -close)?;
        let (p2, n2) = self.cast_on(handle, c - close * 0.2, close)?;
        let width = (p1 - p2).dot(close);
        let fits = (0.004..opening - 0.006).contains(&width)
            && n1.dot(close) >= 0.9
            && n2.dot(-close) >= 0.9;
        fits.then_some(((p1 + p2) / 2.0, width))
    }

    /// Whether the finger pads, open just wider than `width` around `centre`, stay outside the
    /// object along their length (1 cm past the TCP back to 4.5 cm before it).
    fn pads_clear(
        &self,
        handle: RigidBodyHandle,
        centre: DVec3,
        close: DVec3,
        approach: DVec3,
        width: f64,
    ) -> bool {
        let body = &self.physics.bodies[handle];
        for side in [1.0, -1.0] {
            for t in [0.01, 0.0, -0.015, -0.03, -0.045] {
                let p = centre + close * side * (width / 2.0 + 0.006) + approach * t;
                for &c in body.colliders() {
                    let collider = &self.physics.colliders[c];
                    if collider.shape().contains_point(collider.position(), p.as_vec3()) {
                        return false;
                    }
                }
            }
        }
        true
    }

    /// The first hit of a ray on one body's colliders, with the surface normal there.
    fn cast_on(
        &self,
        handle: RigidBodyHandle,
        origin: DVec3,
        dir: DVec3,
    ) -> Option<(DVec3, DVec3)> {
        let ray = Ray::new(origin.as_vec3(), dir.as_vec3());
        let mut best: Option<(f32, DVec3)> = None;
        for &c in self.physics.bodies[handle].colliders() {
            let collider = &self.physics.colliders[c];
            if let Some(hit) =
                collider.shape().cast_ray_and_get_normal(collider.position(), &ray, 1.0, true)
                && best.is_none_or(|b| hit.time_of_impact < b.0)
            {
                best = Some((hit.time_of_impact, hit.normal.as_dvec3()));
            }
        }
        best.map(|(t, n)| (origin + dir * f64::from(t), n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_correction_makes_up_for_the_slip_and_turn_but_keeps_the_height() {
        use glam::DQuat;
        // Meant to hang 10 cm under the TCP; it slipped 2 cm along the TCP's X, sank 5 mm,
        // and turned 10 degrees about the TCP's Z.
        let meant = DAffine3::from_translation(DVec3::new(0.0, 0.0, 0.1));
        let turn = DQuat::from_rotation_z(10f64.to_radians());
        let slipped = DAffine3::from_rotation_translation(turn, DVec3::new(0.02, 0.0, 0.105));
        let held =
            Held { object: "tool".into(), in_tcp: slipped, meant_in_tcp: meant, aligned: true };
        let down = DQuat::from_rotation_x(std::f64::consts::PI);
        let target = DAffine3::from_rotation_translation(down, DVec3::new(0.5, 0.0, 0.3));
        let corrected = held.corrected(target);
        // Where the object ends: as the target meant across, turned as meant.
        let object = corrected * held.in_tcp;
        let wanted = target * meant;
        assert!((object.translation.x - wanted.translation.x).abs() < 1e-9, "{object:?}");
        assert!((object.translation.y - wanted.translation.y).abs() < 1e-9, "{object:?}");
        assert!(object.matrix3.abs_diff_eq(wanted.matrix3, 1e-9), "{object:?}");
        // The hand at the target's height: the object 5 mm lower than meant.
        assert!((corrected.translation.z - 0.3).abs() < 1e-12);
        assert!((object.translation.z - (wanted.translation.z - 0.005)).abs() < 1e-9);
    }

    #[test]
    fn an_unreachable_pose_is_refused_from_memory_with_the_ik_s_own_answer() {
        let spec = crate::SceneSpec::from_json(r#"{ "robot": { "model": "panda" } }"#).unwrap();
        let world = World::new(&spec).unwrap();
        let far = DAffine3::from_translation(DVec3::new(1.6, 0.4, 0.3));
        let q = world.arm_positions();
        let request = IkRequest::new(far, &q, 7);
        let first = world.solve(far, &q, 7).unwrap_err();
        assert!(UNREACHABLE.with_borrow(|(_, known)| known.contains_key(&request)));
        let again = world.solve(far, &q, 7).unwrap_err();
        let fresh = robot::RobotDescription::panda()
            .inverse_kinematics(far, Some(&q), &IkOptions { seed: 7, ..IkOptions::default() })
            .unwrap_err();
        assert_eq!(first, again);
        assert_eq!(again, ActionError::Unreachable(fresh.to_string()));
    }

    #[test]
    fn only_the_pieces_the_joints_cannot_make_slow_a_line_down() {
        let line = [0.0, 0.1, 0.2, 0.3, 0.4];
        // The third piece is a wrist flip that takes the joints 0.8 s; the others 0.02 s.
        let joints = [0.0, 0.02, 0.04, 0.84, 0.86];
        let t = paced(&line, &joints);
        let pieces: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        for (got, want) in pieces.iter().zip([0.1, 0.1, 0.8, 0.1]) {
            assert!((got - want).abs() < 1e-12, "{pieces:?}");
        }
        assert_eq!(t[0], 0.0);
    }

    #[test]
    fn a_roll_about_the_axis_is_no_swing_and_a_tip_across_it_is() {
        let x = DVec3::X;
        let roll = DQuat::from_rotation_x(0.4);
        assert!(swing_angle(roll, x) < 1e-9);
        let tip = DQuat::from_rotation_y(0.3);
        assert!((swing_angle(tip, x) - 0.3).abs() < 1e-9);
        // Both: only the tip counts.
        assert!((swing_angle(tip * roll, x) - 0.3).abs() < 1e-9);
        assert!(
            (swing_angle(DQuat::from_rotation_z(std::f64::consts::PI), x) - std::f64::consts::PI)
                .abs()
                < 1e-9
        );
    }
}
