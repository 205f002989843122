//! The offline planner: the initial grasp / move / release plan for a tool in a task,
//! written from the scene's geometry and the tool's handle (deterministic, no model). It
//! is a starting point for the optimiser, which moves every waypoint by up to 0.2 m.

use glam::DVec3;
use sim::rollout::Action;
use tasks::task::TOOL;
use tasks::{Affordance, MetricSpec, TaskSpec};

/// What the planner needs to know of the tool, in its own frame (Z up as it lies at its
/// slot): where the gripper holds it and how far its lowest point is below that.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolShape {
    /// The handle's centre.
    pub handle: DVec3,
    /// The lowest z of the tool.
    pub bottom: f64,
}

impl ToolShape {
    /// How far below the TCP the tool's lowest point hangs after a top-down grasp at the
    /// handle's centre.
    fn drop(&self) -> f64 {
        self.handle.z - self.bottom
    }
}

/// The gripper pointing straight down (extrinsic XYZ degrees).
const DOWN: [f64; 3] = [180.0, 0.0, 0.0];
/// Clearance kept above what the tool passes over, metres.
const CLEAR: f64 = 0.08;

/// The centre and top of the task's material, or of the object its metric is about.
fn target(task: &TaskSpec) -> (DVec3, f64) {
    if let Some(m) = &task.scene.mpm
        && let Some(b) = m.bodies.first()
    {
        let (lo, hi) = (DVec3::from(b.lo), DVec3::from(b.hi));
        return ((lo + hi) / 2.0, hi.z);
    }
    let name = match &task.metric {
        MetricSpec::Reach { object, .. }
        | MetricSpec::Upright { object }
        | MetricSpec::Lift { object, .. }
        | MetricSpec::Height { object, .. } => Some(object.as_str()),
        MetricSpec::Inside { container } | MetricSpec::Filled { container } => {
            Some(container.as_str())
        }
        _ => None,
    };
    let object = name.and_then(|n| task.scene.objects.iter().find(|o| o.name == n));
    match object {
        Some(o) => {
            let p = DVec3::from(o.pos);
            (p, p.z + 0.1)
        }
        None => (DVec3::new(0.4, 0.0, 0.0), 0.1),
    }
}

/// A planned move to `p` (around obstacles).
fn go(p: DVec3) -> Action {
    Action::Move { pos: p.to_array(), euler: DOWN }
}

/// A straight stroke to `p` at 10 cm/s, into whatever is there (dough, a bar to push).
fn stroke(p: DVec3) -> Action {
    Action::Line { pos: p.to_array(), euler: DOWN, speed: 0.1 }
}

/// The initial plan for `tool` in `task`, by the task's first affordance.
pub fn initial_plan(task: &TaskSpec, tool: &ToolShape) -> Vec<Action> {
    let (centre, top) = target(task);
    let drop = tool.drop();
    // The TCP height that puts the tool's lowest point at `z`.
    let tcp = |x: f64, y: f64, z: f64| DVec3::new(x, y, z + drop);
    let above = tcp(centre.x, centre.y, top + CLEAR);
    let mut plan = vec![Action::Grasp { obj: TOOL.into(), euler: DOWN }];
    match task.affordances.first() {
        Some(Affordance::FlatPress) => {
            let press = match task.metric {
                MetricSpec::Flatten { target, .. } => target / 2.0,
                _ => 0.01,
            };
            plan.extend([go(above), stroke(tcp(centre.x, centre.y, press)), stroke(above)]);
        }
        Some(Affordance::Mould) => {
            plan.extend([go(above), stroke(tcp(centre.x, centre.y, 0.002)), stroke(above)]);
        }
        Some(Affordance::ThinBlade) => {
            // Cut down through the middle, then push one half away along the bar.
            let half = centre.x + 0.03;
            plan.extend([
                go(above),
                stroke(tcp(centre.x, centre.y, 0.0)),
                stroke(above),
                go(tcp(half + 0.04, centre.y, top + CLEAR)),
                stroke(tcp(centre.x + 0.005, centre.y, 0.004)),
                stroke(tcp(centre.x + 0.12, centre.y, 0.004)),
                stroke(tcp(centre.x + 0.12, centre.y, top + CLEAR)),
            ]);
        }
        _ => {
            // Bring the tool to the object, down onto it, and back up.
            plan.extend([go(above), stroke(tcp(centre.x, centre.y, top)), stroke(above)]);
        }
    }
    plan
}
