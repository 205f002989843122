//! Scoring a candidate: build the tool, put it in the task's scene, run the plan, and read
//! the task's metric off what is left. A trait, so that the same search runs on this
//! machine (`Simulator`) or on a worker fleet.

use serde::{Deserialize, Serialize};
use sim::rollout::{Action, ActionStatus};
use tasks::task::TOOL;
use tasks::{Outcome, Score, TaskSpec};
use tool::ToolDesign;

/// A tool and the plan that uses it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub tool: ToolDesign,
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
    pub(crate) fn failed(reason: String) -> Evaluation {
        let score =
            Score { p: 0.0, success: false, parts: Default::default(), reason: reason.clone() };
        Evaluation { score, statuses: Vec::new(), failure: Some(reason) }
    }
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
    ) -> Result<(sim::World, geometry::Mesh, Evaluation), String> {
        let built = tool::build(&candidate.tool, &tool::NoMeshSource, &self.build)
            .map_err(|e| format!("the tool does not build: {e}"))?;
        let mesh = built.mesh;
        let lookup = |name: &str| if name == TOOL { Some(mesh.clone()) } else { task.mesh(name) };
        let mut world = sim::World::with_meshes(&task.scene_with_tool(), &lookup)
            .map_err(|e| format!("the scene does not build: {e}"))?;
        let initial_poses = sim::rollout::pose_records(&world);
        let initial_particles = particles(&world);
        let result = sim::rollout::run_actions(&mut world, &candidate.plan, seed);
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
        let score = task.metric.score(&outcome, &task.cavities(&outcome.final_poses));
        Ok((world, mesh, Evaluation { score, statuses: result.statuses, failure: result.failure }))
    }
}

impl Evaluator for Simulator {
    fn evaluate(&self, task: &TaskSpec, candidate: &Candidate, seed: u64) -> Evaluation {
        match self.rollout(task, candidate, seed) {
            Ok((_, _, evaluation)) => evaluation,
            Err(reason) => Evaluation::failed(reason),
        }
    }
}
