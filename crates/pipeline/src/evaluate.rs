//! Scoring a candidate: build the tool, put it in the task's scene, run the plan, and read
//! the task's metric off what is left. A trait, so that the same search runs on this
//! machine (`Simulator`) or on a worker fleet.

use serde::{Deserialize, Serialize};
use sim::profile::{self, Stage};
use sim::rollout::{Action, ActionStatus};
use tasks::task::TOOL;
use tasks::{Outcome, Score, TaskSpec};
use tool::ToolDesign;

/// A tool and the plan that uses it; no tool for the gripper on its own (the baseline
/// "no tool", whose plan grasps the task's objects directly).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool: Option<ToolDesign>,
    pub plan: Vec<Action>,
}

/// How a candidate did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub score: Score,
    pub statuses: Vec<ActionStatus>,
    /// Set when the candidate could not be tried or its rollout failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

impl Evaluation {
    /// A candidate that could not be tried, scored 0 with the reason.
    pub fn failed(reason: String) -> Evaluation {
        let score =
            Score { p: 0.0, success: false, parts: Default::default(), reason: reason.clone() };
        Evaluation { score, statuses: Vec::new(), failure: Some(reason) }
    }
}

/// What a rollout job on the queue carries: everything the rollout is a pure function of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutJob {
    pub task: TaskSpec,
    pub candidate: Candidate,
    pub seed: u64,
}

/// What a completed rollout job holds: the evaluation and the seconds the rollout took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutResult {
    pub evaluation: Evaluation,
    pub seconds: f64,
}

/// Anything that scores candidates for a task. Must be deterministic in (task, candidate,
/// seed), whatever thread it runs on.
pub trait Evaluator: Sync {
    fn evaluate(&self, task: &TaskSpec, candidate: &Candidate, seed: u64) -> Evaluation;
}

/// Rollouts in this process.
#[derive(Debug, Clone, Default)]
pub struct Simulator {
    pub build: tool::BuildOptions,
    /// Keep a frame every this many simulated seconds (for a GIF of the rollout).
    pub frame_every: Option<f64>,
    /// The meshes of the tools' `mesh` parts, made once before the search.
    pub meshes: tool::MeshLibrary,
}

/// A rollout as [`Simulator::rollout`] leaves it.
#[derive(Debug)]
pub struct Rollout {
    /// The world at the end.
    pub world: sim::World,
    /// The tool's mesh, when there is a tool.
    pub mesh: Option<geometry::Mesh>,
    /// The scene the rollout ran: the task's, with the tool at its placement when there
    /// was one (what its frames are pictures of).
    pub scene: sim::SceneSpec,
    pub evaluation: Evaluation,
    /// Frames, when [`Simulator::frame_every`] asks for them.
    pub frames: Vec<sim::Frame>,
}

fn particles(world: &sim::World) -> Vec<Vec<glam::Vec3>> {
    world.mpm.as_ref().map(|m| m.sets.iter().map(|s| s.x.clone()).collect()).unwrap_or_default()
}

impl Simulator {
    /// [`Evaluator::evaluate`], also handing back the world as the rollout left it (for
    /// pictures of the result) and the tool's mesh; `Err` when the tool or the scene does
    /// not build.
    pub fn rollout(
        &self,
        task: &TaskSpec,
        candidate: &Candidate,
        seed: u64,
    ) -> Result<Rollout, String> {
        let (mesh, hulls, grip) = match &candidate.tool {
            Some(t) => {
                let building = profile::scope(Stage::ToolBuild);
                let built = tool::build(t, &self.meshes, &self.build)
                    .map_err(|e| format!("the tool does not build: {e}"))?;
                drop(building);
                let grip = built.grip().to_array();
                let _hulls = profile::scope(Stage::Hulls);
                let hulls = built.hulls();
                (Some(built.mesh), hulls, Some(grip))
            }
            None => (None, Vec::new(), None),
        };
        let lookup = |name: &str| match (&mesh, name == TOOL) {
            (Some(m), true) => Some(sim::SceneMesh { mesh: m.clone(), hulls: hulls.clone() }),
            _ => task.scene_mesh(name),
        };
        let scene = match &candidate.tool {
            Some(t) => task.scene_with_tool(grip, Some((t.placement.pos, t.placement.euler))),
            None => task.scene.clone(),
        };
        let mut world = sim::World::with_meshes(&scene, &lookup)
            .map_err(|e| format!("the scene does not build: {e}"))?;
        let initial_poses = sim::rollout::pose_records(&world);
        let initial_particles = particles(&world);
        let mut result = sim::rollout::run_actions_recording(
            &mut world,
            &candidate.plan,
            seed,
            self.frame_every,
            task.settle,
        );
        let frames = std::mem::take(&mut result.frames);
        let outcome = Outcome {
            initial_poses,
            final_particles: particles(&world),
            initial_particles,
            particle_volumes: world
                .mpm
                .as_ref()
                .map(|m| m.sets.iter().map(|s| f64::from(s.volume)).collect())
                .unwrap_or_default(),
            contacts: result.contacts,
            failure: result.failure.clone(),
            final_poses: result.final_poses,
        };
        let scoring = profile::scope(Stage::Metric);
        let score = task.metric.score(&outcome, &task.cavities(&outcome.final_poses));
        drop(scoring);
        let evaluation = Evaluation { score, statuses: result.statuses, failure: result.failure };
        Ok(Rollout { world, mesh, scene, evaluation, frames })
    }
}

impl Evaluator for Simulator {
    fn evaluate(&self, task: &TaskSpec, candidate: &Candidate, seed: u64) -> Evaluation {
        match self.rollout(task, candidate, seed) {
            Ok(rollout) => rollout.evaluation,
            Err(reason) => Evaluation::failed(reason),
        }
    }
}
