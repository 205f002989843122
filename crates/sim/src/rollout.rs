//! A rollout: a list of actions run on a fresh world, with every action's status, the joint
//! trajectory, the objects' final poses and who touched whom.

use std::collections::BTreeMap;

use glam::DVec3;
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::actions::{ActionOptions, Actor};
use crate::scene::{SceneError, SceneSpec};
use crate::world::{World, from_pose};

/// One of the planner's actions, as the tool-user agent writes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Action {
    /// Move the TCP to `pos` with the gripper at `euler` (degrees, extrinsic XYZ).
    Move { pos: [f64; 3], euler: [f64; 3] },
    /// Move the TCP along a straight line to `pos` at `speed` m/s, not planned around
    /// anything: a press, a cut or a push, meant to meet what is in the way.
    Line {
        pos: [f64; 3],
        euler: [f64; 3],
        #[serde(default = "line_speed")]
        speed: f64,
    },
    /// Grasp the named object with the gripper near `euler`.
    Grasp { obj: String, euler: [f64; 3] },
    /// Open the fingers and let go.
    Release {},
}

fn line_speed() -> f64 {
    0.05
}

/// How one action went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionStatus {
    pub index: usize,
    pub ok: bool,
    /// Why it failed; empty when it did not.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub reason: String,
    /// Simulated time when it finished, seconds.
    pub time: f64,
}

/// A pose as position and quaternion (x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    pub pos: [f64; 3],
    pub quat: [f64; 4],
}

/// Two things that touched, and when they first did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactEvent {
    pub a: String,
    pub b: String,
    pub first_time: f64,
}

/// Everything a metric or a person needs from a rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutResult {
    pub statuses: Vec<ActionStatus>,
    /// Joint angles at every control step.
    pub trajectory: Vec<Vec<f64>>,
    pub dt: f64,
    pub final_poses: BTreeMap<String, PoseRecord>,
    pub contacts: Vec<ContactEvent>,
    /// Set when the simulation blew up; the rollout stops there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

/// Run `actions` on a fresh world built from `scene`. Failed actions are recorded and the
/// rollout goes on; numerical trouble ends it as a failure with a reason.
pub fn rollout(
    scene: &SceneSpec,
    actions: &[Action],
    seed: u64,
) -> Result<RolloutResult, SceneError> {
    rollout_with_meshes(scene, actions, seed, &|_| None)
}

/// [`rollout`] for a scene with mesh objects, which `meshes` provides by name.
pub fn rollout_with_meshes(
    scene: &SceneSpec,
    actions: &[Action],
    seed: u64,
    meshes: &dyn Fn(&str) -> Option<geometry::Mesh>,
) -> Result<RolloutResult, SceneError> {
    let mut world = World::with_meshes(scene, meshes)?;
    Ok(run_actions(&mut world, actions, seed))
}

/// Every object's pose now, by name.
pub fn pose_records(world: &World) -> BTreeMap<String, PoseRecord> {
    world
        .objects
        .iter()
        .map(|(name, h)| {
            let p = from_pose(world.physics.bodies[*h].position());
            let q = glam::DQuat::from_mat3(&p.matrix3);
            (name.clone(), PoseRecord { pos: p.translation.to_array(), quat: [q.x, q.y, q.z, q.w] })
        })
        .collect()
}

/// Run `actions` on `world` as [`rollout`] does, leaving the world in its final state for
/// callers that measure it (particles, poses).
pub fn run_actions(world: &mut World, actions: &[Action], seed: u64) -> RolloutResult {
    world.recorder = Some(Recorder::default());
    let mut actor = Actor::new(ActionOptions { seed, ..ActionOptions::default() });
    let mut statuses = Vec::with_capacity(actions.len());
    let mut failure = None;
    for (index, action) in actions.iter().enumerate() {
        let result = match action {
            Action::Move { pos, euler } => world.move_to(&actor, DVec3::from(*pos), *euler),
            Action::Line { pos, euler, speed } => {
                let target = robot::pose_from_euler_degrees(DVec3::from(*pos), *euler);
                world.move_linear(&actor, target, speed.clamp(0.005, 1.0))
            }
            Action::Grasp { obj, euler } => world.grasp(&mut actor, obj, *euler),
            Action::Release {} => world.release(&mut actor),
        };
        let reason = result.as_ref().err().map(ToString::to_string).unwrap_or_default();
        statuses.push(ActionStatus { index, ok: result.is_ok(), reason, time: world.time });
        if let Some(body) = world.blown_up() {
            failure = Some(format!("the simulation blew up: {body} left the scene"));
            break;
        }
    }
    let recorder = world.recorder.take().unwrap_or_default();
    let final_poses = pose_records(world);
    RolloutResult {
        statuses,
        trajectory: recorder.trajectory,
        dt: world.dt(),
        final_poses,
        contacts: recorder
            .contacts
            .into_iter()
            .map(|((a, b), first_time)| ContactEvent { a, b, first_time })
            .collect(),
        failure,
    }
}

/// What a world records while it steps.
#[derive(Debug, Clone, Default)]
pub struct Recorder {
    pub trajectory: Vec<Vec<f64>>,
    /// Pair of names (sorted) to the first time they touched.
    pub contacts: BTreeMap<(String, String), f64>,
}

impl World {
    /// The name of what a collider belongs to: an object, the ground, or a robot part.
    pub fn collider_owner(&self, collider: ColliderHandle) -> String {
        let Some(body) = self.physics.colliders.get(collider).and_then(|c| c.parent()) else {
            return "?".into();
        };
        if let Some((name, _)) = self.objects.iter().find(|(_, h)| *h == body) {
            return name.clone();
        }
        if let Some(arm) = &self.arm {
            if arm.finger_bodies.contains(&body) {
                return "robot:finger".into();
            }
            if let Some(k) = arm.links.iter().position(|&l| l == body) {
                return if k + 1 == arm.links.len() {
                    "robot:hand".into()
                } else {
                    format!("robot:link{}", k + 1)
                };
            }
            if arm.base == body {
                return "robot:base".into();
            }
        }
        "ground".into()
    }

    /// Note the arm's configuration and any new contacts (called after every step).
    pub(crate) fn record(&mut self) {
        if self.recorder.is_none() {
            return;
        }
        let q = self.arm_positions();
        let mut touching = Vec::new();
        for pair in self.physics.narrow_phase.contact_pairs() {
            // Touching is pushing: the solver also keeps speculative contacts a few
            // millimetres apart, which exchange no impulse.
            if pair.manifolds().iter().any(|m| m.points.iter().any(|p| p.data.impulse > 0.0)) {
                let (a, b) =
                    (self.collider_owner(pair.collider1), self.collider_owner(pair.collider2));
                if a != b {
                    touching.push(if a < b { (a, b) } else { (b, a) });
                }
            }
        }
        let time = self.time;
        if let Some(r) = self.recorder.as_mut() {
            r.trajectory.push(q);
            for pair in touching {
                r.contacts.entry(pair).or_insert(time);
            }
        }
    }
}
