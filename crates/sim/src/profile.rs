//! Where a rollout's wall time goes, by stage, for `robotsmith bench rollouts`. Off unless a
//! thread turns it on with [`start`]; then every [`scope`] charges the time spent inside it,
//! less its nested scopes, to its stage. What a grasp trial does in its fork (planning,
//! stepping) counts as the grasp trial. Timing never feeds back into the simulation.

use std::cell::RefCell;
use std::time::Instant;

use serde::{Deserialize, Serialize};

/// The stages a rollout's time is split into.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The tool's CSG, voxelisation, surface and simplification.
    ToolBuild,
    /// Convex pieces: the tool's exact ones and any V-HACD of a mesh object.
    Hulls,
    /// The rapier world, the arm, the material and its colliders' distance fields.
    SceneBuild,
    /// Inverse kinematics, path planning and time parametrisation.
    Planning,
    /// Trial grasps in forks of the world, and finding their candidates.
    GraspTrials,
    /// rapier's steps in the rollout itself.
    RigidSteps,
    /// The MPM's substeps and its coupling to the bodies.
    MpmSubsteps,
    /// Reading the metric off the outcome.
    Metric,
    /// Everything not inside a stage (recording contacts, bookkeeping).
    Other,
}

impl Stage {
    pub const ALL: [Stage; 9] = [
        Stage::ToolBuild,
        Stage::Hulls,
        Stage::SceneBuild,
        Stage::Planning,
        Stage::GraspTrials,
        Stage::RigidSteps,
        Stage::MpmSubsteps,
        Stage::Metric,
        Stage::Other,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Stage::ToolBuild => "tool_build",
            Stage::Hulls => "hulls",
            Stage::SceneBuild => "scene_build",
            Stage::Planning => "planning",
            Stage::GraspTrials => "grasp_trials",
            Stage::RigidSteps => "rigid_steps",
            Stage::MpmSubsteps => "mpm_substeps",
            Stage::Metric => "metric",
            Stage::Other => "other",
        }
    }
}

/// Wall seconds per stage, in [`Stage::ALL`]'s order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    pub seconds: [f64; 9],
}

impl Profile {
    pub fn get(&self, stage: Stage) -> f64 {
        self.seconds[stage as usize]
    }

    pub fn total(&self) -> f64 {
        self.seconds.iter().sum()
    }
}

struct State {
    profile: Profile,
    stack: Vec<Stage>,
    since: Instant,
}

impl State {
    /// Charge the time since the last change to the stage on top.
    fn charge(&mut self) {
        let now = Instant::now();
        let top = self.stack.last().copied().unwrap_or(Stage::Other);
        self.profile.seconds[top as usize] += (now - self.since).as_secs_f64();
        self.since = now;
    }
}

thread_local! {
    static STATE: RefCell<Option<State>> = const { RefCell::new(None) };
}

/// Start timing this thread's stages (from zero).
pub fn start() {
    STATE.with(|s| {
        *s.borrow_mut() =
            Some(State { profile: Profile::default(), stack: Vec::new(), since: Instant::now() });
    });
}

/// Stop timing and hand back what was measured since [`start`] (zeros if it was not called).
pub fn finish() -> Profile {
    STATE.with(|s| {
        let mut state = s.borrow_mut().take();
        if let Some(state) = state.as_mut() {
            state.charge();
        }
        state.map(|s| s.profile).unwrap_or_default()
    })
}

/// Time spent until the guard drops counts as `stage` (inside a grasp trial, as the trial).
#[must_use = "the stage ends when the guard drops"]
pub fn scope(stage: Stage) -> Scope {
    let on = STATE.with(|s| {
        let mut s = s.borrow_mut();
        let Some(state) = s.as_mut() else { return false };
        state.charge();
        let stage = match state.stack.last() {
            Some(Stage::GraspTrials) => Stage::GraspTrials,
            _ => stage,
        };
        state.stack.push(stage);
        true
    });
    Scope { on }
}

/// See [`scope`].
#[derive(Debug)]
pub struct Scope {
    on: bool,
}

impl Drop for Scope {
    fn drop(&mut self) {
        if !self.on {
            return;
        }
        STATE.with(|s| {
            if let Some(state) = s.borrow_mut().as_mut() {
                state.charge();
                state.stack.pop();
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spin(seconds: f64) {
        let t = Instant::now();
        while t.elapsed().as_secs_f64() < seconds {
            std::hint::black_box(0);
        }
    }

    #[test]
    fn nested_scopes_charge_their_own_time_and_trials_keep_theirs() {
        let wall = Instant::now();
        start();
        {
            let _a = scope(Stage::Planning);
            spin(0.01);
            {
                let _b = scope(Stage::RigidSteps);
                spin(0.02);
            }
        }
        {
            let _t = scope(Stage::GraspTrials);
            let _inner = scope(Stage::RigidSteps);
            spin(0.01);
        }
        let p = finish();
        let wall = wall.elapsed().as_secs_f64();
        assert!(p.get(Stage::Planning) >= 0.01, "{p:?}");
        assert!(p.get(Stage::RigidSteps) >= 0.02, "{p:?}");
        assert!(p.get(Stage::GraspTrials) >= 0.01, "{p:?}");
        // Nothing is counted twice: the stages add up to no more than the time that passed.
        assert!(p.total() <= wall, "{p:?} in {wall} s");
        // Off again: scopes charge nothing and finish reads zeros.
        let _off = scope(Stage::Metric);
        assert_eq!(finish(), Profile::default());
    }
}
