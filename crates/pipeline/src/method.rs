//! The methods of the benchmark protocol: how each starts (which tool, which plan) and
//! how much of the joint vector it searches. Every method here runs offline.

use serde::{Deserialize, Serialize};
use tasks::TaskSpec;

use crate::evaluate::Candidate;
use crate::optimise::OptimiseOptions;
use crate::plan::{ToolShape, initial_plan, no_tool_plan};

/// A row of the paper's tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The gripper alone, its trajectory optimised.
    NoTool,
    /// The offline designer's tool and the offline planner's plan, both optimised.
    Ours,
    /// Ours as designed and planned, not optimised (the ablation "without optimizer").
    NoOptimiser,
    /// Ours with only the plan optimised (the ablation "without tool optimisation").
    FrozenTool,
}

impl Method {
    pub const ALL: [Method; 4] =
        [Method::NoTool, Method::Ours, Method::NoOptimiser, Method::FrozenTool];

    pub fn name(self) -> &'static str {
        match self {
            Method::NoTool => "no_tool",
            Method::Ours => "ours",
            Method::NoOptimiser => "no_optimiser",
            Method::FrozenTool => "frozen_tool",
        }
    }

    /// The row label in the paper's tables.
    pub fn label(self) -> &'static str {
        match self {
            Method::NoTool => "No Tool",
            Method::Ours => "Ours (offline designer)",
            Method::NoOptimiser => "Ours w/o optimizer",
            Method::FrozenTool => "Ours w/o tool optimization",
        }
    }

    pub fn parse(name: &str) -> Result<Method, String> {
        Method::ALL.into_iter().find(|m| m.name() == name).ok_or_else(|| {
            let known: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
            format!("unknown method '{name}' (known: {})", known.join(", "))
        })
    }

    /// The search options for this method from the run's; `None` when it does not search.
    pub fn options(self, base: &OptimiseOptions) -> Option<OptimiseOptions> {
        match self {
            Method::NoOptimiser => None,
            Method::FrozenTool => Some(OptimiseOptions { freeze_tool: true, ..base.clone() }),
            Method::NoTool | Method::Ours => Some(base.clone()),
        }
    }
}

/// Where a method starts on a task.
#[derive(Debug, Clone)]
pub struct Start {
    pub candidate: Candidate,
    /// The designer's proposal, for methods with a tool.
    pub design: Option<agents::Design>,
}

/// The starting candidate of `method` on `task`: the offline designer's tool (built with
/// `build`) and the offline planner's plan for it, or the gripper-only plan.
pub fn start(task: &TaskSpec, method: Method, build: &tool::BuildOptions) -> Result<Start, String> {
    if method == Method::NoTool {
        return Ok(Start {
            candidate: Candidate { tool: None, plan: no_tool_plan(task) },
            design: None,
        });
    }
    let design = agents::design(task).map_err(|e| e.to_string())?;
    let built = tool::build(&design.tool, &tool::NoMeshSource, build)
        .map_err(|e| format!("the designed tool does not build: {e}"))?;
    let plan = initial_plan(task, &ToolShape::of(&built, &design.tool.placement));
    Ok(Start {
        candidate: Candidate { tool: Some(design.tool.clone()), plan },
        design: Some(design),
    })
}
