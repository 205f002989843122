//! A rollout: a list of actions run on a fresh world, with every action's status, the joint
//! trajectory, the objects' final poses and who touched whom.

use std::collections::BTreeMap;

use glam::{DAffine3, DVec3};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::actions::{ActionError, ActionOptions, Actor};
use crate::scene::{SceneError, SceneSpec};
use crate::world::{World, from_pose};

/// One of the planner's actions, as the tool-user agent writes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Action {
    /// Move the TCP to `pos` with the gripper at `euler` (degrees, extrinsic XYZ) along a
    /// planned path around the fixed objects and, where it can, the free ones (a push is a
    /// `Line`).
    Move { pos: [f64; 3], euler: [f64; 3] },
    /// Move the TCP along a straight line to `pos` at `speed` m/s, not planned around
    /// anything: a press, a cut or a push, meant to meet what is in the way.
    Line {
        pos: [f64; 3],
        euler: [f64; 3],
        #[serde(default = "line_speed")]
        speed: f64,
    },
    /// Grasp the named object with the gripper near `euler`. With `align`, the moves that
    /// follow, until it is let go, put the object where they would have had it sat in the
    /// hand as it lay under the gripper at its grip: the slip across the grasp and its turn
    /// are made up for, not the height (see [`crate::actions::Held::corrected`]).
    Grasp {
        obj: String,
        euler: [f64; 3],
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        align: bool,
    },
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
    /// Where `a` was touched (by `b`'s surface) and where `b` was, each in its own body's
    /// frame (for objects; the ground and robot parts in the world's): at most
    /// [`CONTACT_POINTS`] per side, no two within 5 mm. Metrics read where an object was
    /// touched from these ("bowl:inner").
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub on_a: Vec<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub on_b: Vec<[f64; 3]>,
}

/// The most contact points kept per side of a touching pair.
pub const CONTACT_POINTS: usize = 64;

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
    /// Snapshots at a fixed interval, when the caller asked for them (for a GIF).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frames: Vec<Frame>,
}

/// The whole scene at one moment of a rollout: enough to draw it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    pub time: f64,
    /// The arm's joint angles (empty without an arm).
    pub q: Vec<f64>,
    pub poses: BTreeMap<String, PoseRecord>,
    /// Every particle set's positions.
    pub particles: Vec<Vec<[f32; 3]>>,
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
    meshes: &crate::world::MeshProvider,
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

/// A planned TCP target, made up for how what the hand holds sits in it when it was
/// grasped to be aligned ([`crate::actions::Held::corrected`]); unchanged otherwise.
fn correct(actor: &Actor, target: DAffine3) -> DAffine3 {
    match &actor.held {
        Some(held) if held.aligned => held.corrected(target),
        _ => target,
    }
}

/// Run `actions` on `world` as [`rollout`] does, leaving the world in its final state for
/// callers that measure it (particles, poses).
pub fn run_actions(world: &mut World, actions: &[Action], seed: u64) -> RolloutResult {
    run_actions_recording(world, actions, seed, None, 0.0)
}

/// [`run_actions`], also keeping a [`Frame`] every `frame_every` seconds of simulated time
/// (and one at the start and at the end) when it is given; after the last action the world
/// runs on for `settle` seconds, the arm holding where it stopped (water still running
/// through a funnel has not yet arrived).
pub fn run_actions_recording(
    world: &mut World,
    actions: &[Action],
    seed: u64,
    frame_every: Option<f64>,
    settle: f64,
) -> RolloutResult {
    let mut recorder = Recorder { frame_every, ..Recorder::default() };
    if frame_every.is_some() {
        recorder.frames.push(world.frame());
        recorder.next_frame = world.time + frame_every.unwrap_or(0.0);
    }
    world.recorder = Some(recorder);
    let mut actor = Actor::new(ActionOptions { seed, ..ActionOptions::default() });
    let mut statuses = Vec::with_capacity(actions.len());
    let mut failure = None;
    for (index, action) in actions.iter().enumerate() {
        let result = match action {
            Action::Move { pos, euler } => {
                let target = robot::pose_from_euler_degrees(DVec3::from(*pos), *euler);
                world.move_to_pose(&actor, correct(&actor, target))
            }
            Action::Line { pos, euler, speed } => {
                let target = robot::pose_from_euler_degrees(DVec3::from(*pos), *euler);
                world.move_linear(&actor, correct(&actor, target), speed.clamp(0.005, 1.0))
            }
            Action::Grasp { obj, euler, align } => {
                let grasped = world.grasp(&mut actor, obj, *euler);
                // Only a grasp that held: a failed one leaves what the hand held before.
                if grasped.is_ok()
                    && let Some(held) = &mut actor.held
                {
                    held.aligned = *align;
                }
                grasped
            }
            Action::Release {} => world.release(&mut actor),
        };
        let reason = result.as_ref().err().map(ToString::to_string).unwrap_or_default();
        statuses.push(ActionStatus { index, ok: result.is_ok(), reason, time: world.time });
        failure = blow_up(world);
        if failure.is_some() {
            break;
        }
    }
    if failure.is_none() && settle > 0.0 {
        let end = world.time + settle;
        while world.time < end - 1e-9 {
            world.step();
        }
        failure = blow_up(world);
    }
    let mut recorder = world.recorder.take().unwrap_or_default();
    if recorder.frame_every.is_some() {
        recorder.frames.push(world.frame());
    }
    let final_poses = pose_records(world);
    RolloutResult {
        statuses,
        trajectory: recorder.trajectory,
        dt: world.dt(),
        final_poses,
        contacts: recorder
            .contacts
            .into_iter()
            .map(|((a, b), (first_time, on_a, on_b))| ContactEvent {
                a,
                b,
                first_time,
                on_a: on_a.iter().map(|p| p.to_array()).collect(),
                on_b: on_b.iter().map(|p| p.to_array()).collect(),
            })
            .collect(),
        failure,
        frames: recorder.frames,
    }
}

/// Why the rollout stops, when a body has left the scene: the action error's words.
fn blow_up(world: &World) -> Option<String> {
    world.blown_up().map(|body| ActionError::BlownUp(body).to_string())
}

/// When a pair first touched, and where on each of them.
pub type Touch = (f64, Vec<DVec3>, Vec<DVec3>);

/// What a world records while it steps.
#[derive(Debug, Clone, Default)]
pub struct Recorder {
    pub trajectory: Vec<Vec<f64>>,
    /// Pair of names (sorted) to the first time they touched and where, on each.
    pub contacts: BTreeMap<(String, String), Touch>,
    /// Seconds between frames, when frames are kept, and when the next is due.
    pub frame_every: Option<f64>,
    pub next_frame: f64,
    pub frames: Vec<Frame>,
}

impl Recorder {
    /// A recorder for a trial run in a fork of this world that may become the rollout's:
    /// the contacts so far (new points are kept against them), the frame clock, and
    /// nothing of the trajectory or the frames, which [`Recorder::absorb`] appends.
    pub fn for_trial(&self) -> Recorder {
        Recorder {
            trajectory: Vec::new(),
            contacts: self.contacts.clone(),
            frame_every: self.frame_every,
            next_frame: self.next_frame,
            frames: Vec::new(),
        }
    }

    /// Take on what a [`Recorder::for_trial`] recorded after this one stopped: the same
    /// record as one recorder kept through both.
    pub fn absorb(&mut self, trial: Recorder) {
        self.trajectory.extend(trial.trajectory);
        self.frames.extend(trial.frames);
        self.contacts = trial.contacts;
        self.next_frame = trial.next_frame;
    }
}

impl World {
    /// A fork that records as this world would from here on: for a trial that may become
    /// the rollout's own ([`World::take_on`]).
    pub fn fork_recording(&self) -> World {
        let mut trial = self.fork();
        trial.recorder = self.recorder.as_ref().map(Recorder::for_trial);
        trial
    }

    /// Become `trial`, a [`World::fork_recording`] of this world stepped on, keeping one
    /// record through both: what this world would be had it taken the trial's steps.
    pub fn take_on(&mut self, mut trial: World) {
        let mut recorder = self.recorder.take();
        if let (Some(r), Some(t)) = (recorder.as_mut(), trial.recorder.take()) {
            r.absorb(t);
        }
        *self = trial;
        self.recorder = recorder;
    }

    /// The scene as it is now, to draw later.
    pub fn frame(&self) -> Frame {
        let particles = self
            .mpm
            .as_ref()
            .map(|m| m.sets.iter().map(|s| s.x.iter().map(|p| p.to_array()).collect()).collect())
            .unwrap_or_default();
        Frame { time: self.time, q: self.arm_positions(), poses: pose_records(self), particles }
    }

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
            if pair.total_impulse_magnitude() <= 0.0 {
                continue;
            }
            let (a, b) = (self.collider_owner(pair.collider1), self.collider_owner(pair.collider2));
            if a == b {
                continue;
            }
            let (Some(c1), Some(c2)) = (
                self.physics.colliders.get(pair.collider1),
                self.physics.colliders.get(pair.collider2),
            ) else {
                continue;
            };
            let points = pushing_points(pair, c1, c2);
            // Where each was touched, in its owner's frame (its body's for objects), by the
            // other's surface point: a mesh object's collider is convex pieces whose faces may
            // cut across a cavity, while what touches it is where it really is.
            let frame = |owner: &str| -> DAffine3 {
                match self.object(owner) {
                    Some(h) => from_pose(self.physics.bodies[h].position()).inverse(),
                    None => DAffine3::IDENTITY,
                }
            };
            let (fa, fb) = (frame(&a), frame(&b));
            let on_a: Vec<DVec3> = points.iter().map(|(_, p)| fa.transform_point3(*p)).collect();
            let on_b: Vec<DVec3> = points.iter().map(|(p, _)| fb.transform_point3(*p)).collect();
            touching.push(if a < b { (a, b, on_a, on_b) } else { (b, a, on_b, on_a) });
        }
        let time = self.time;
        let frame = match self.recorder.as_ref() {
            Some(r) if r.frame_every.is_some() && time + 1e-9 >= r.next_frame => Some(self.frame()),
            _ => None,
        };
        if let Some(r) = self.recorder.as_mut() {
            if let Some(frame) = frame {
                r.frames.push(frame);
                r.next_frame += r.frame_every.unwrap_or(f64::INFINITY);
            }
            r.trajectory.push(q);
            for (a, b, on_a, on_b) in touching {
                let entry = r.contacts.entry((a, b)).or_insert((time, Vec::new(), Vec::new()));
                keep_points(&mut entry.1, on_a);
                keep_points(&mut entry.2, on_b);
            }
        }
    }
}

/// Where a touching pair pushed this step, as (the first collider's surface point, the
/// second's) in the world: every point of the manifolds the solver saw that carried an
/// impulse (for convex pieces, rapier's clusters of the pieces' manifolds, which hold the
/// impulses), read off what the narrow phase already found: a funnel of convex pieces
/// standing in a bottle of others meets it at some dozen points, and asking parry again
/// for their deepest point cost 2 ms a step, a third of fill_bottle's rollout. A pair of
/// two soft surfaces keeps no manifolds and is asked for its deepest point instead.
fn pushing_points(pair: &ContactPair, c1: &Collider, c2: &Collider) -> Vec<(DVec3, DVec3)> {
    let mut points = Vec::new();
    for manifold in pair.solver_manifolds() {
        // A piece of a compound stands at its own pose in its collider.
        let at = |collider: &Collider, piece: Option<&Pose>| {
            piece.map_or(*collider.position(), |p| *collider.position() * *p)
        };
        let (p1, p2) = (at(c1, manifold.subshape_pos1()), at(c2, manifold.subshape_pos2()));
        for contact in manifold.points.iter().filter(|c| c.data.impulse > 0.0) {
            points.push(((p1 * contact.local_p1).as_dvec3(), (p2 * contact.local_p2).as_dvec3()));
        }
    }
    if matches!(pair.contacts, PairContacts::Soft { .. })
        && let Ok(Some(c)) = rapier3d::parry::query::contact(
            c1.position(),
            c1.shape(),
            c2.position(),
            c2.shape(),
            0.002,
        )
    {
        points.push((c.point1.as_dvec3(), c.point2.as_dvec3()));
    }
    points
}

/// Add `new` to `kept`, skipping points within 5 mm of one kept, up to [`CONTACT_POINTS`].
fn keep_points(kept: &mut Vec<DVec3>, new: Vec<DVec3>) {
    for p in new {
        if kept.len() >= CONTACT_POINTS {
            return;
        }
        if kept.iter().all(|k| (*k - p).length_squared() > 0.005 * 0.005) {
            kept.push(p);
        }
    }
}
