//! The methods of the benchmark protocol: how each starts (which tool, which plan) and
//! how much of the joint vector it searches. Every method here runs offline: the Meshy
//! baseline's mesh comes from the mesh source it is given, the offline shapes by default.

use serde::{Deserialize, Serialize};
use tasks::TaskSpec;

use crate::evaluate::Candidate;
use crate::optimise::OptimiseOptions;
use designers::plan::{ToolShape, initial_plan, no_tool_plan};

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
    /// An everyday tool from the retrieval library, picked by BM25 for "a tool for T", its
    /// plan optimised (the tool is a fixed object, not a design).
    Retrieval,
    /// One text-to-3D mesh for "a tool for T" on a cylinder handle, its plan optimised.
    Meshy,
    /// Ours with primitives only (the ablation "without text-to-3D"): a design with `mesh`
    /// parts is refused. The offline designer uses none, so offline this equals ours.
    NoTextTo3d,
}

impl Method {
    pub const ALL: [Method; 7] = [
        Method::NoTool,
        Method::Ours,
        Method::NoOptimiser,
        Method::FrozenTool,
        Method::Retrieval,
        Method::Meshy,
        Method::NoTextTo3d,
    ];
    /// What `bench tasks` runs when not told: the paper's Table 1 rows for ours and its
    /// ablations, and no tool.
    pub const DEFAULT: [Method; 4] =
        [Method::NoTool, Method::Ours, Method::NoOptimiser, Method::FrozenTool];

    pub fn name(self) -> &'static str {
        match self {
            Method::NoTool => "no_tool",
            Method::Ours => "ours",
            Method::NoOptimiser => "no_optimiser",
            Method::FrozenTool => "frozen_tool",
            Method::Retrieval => "retrieval",
            Method::Meshy => "meshy",
            Method::NoTextTo3d => "no_text_to_3d",
        }
    }

    /// The row label in the paper's tables.
    pub fn label(self) -> &'static str {
        match self {
            Method::NoTool => "No Tool",
            Method::Ours => "Ours (offline designer)",
            Method::NoOptimiser => "Ours w/o optimizer",
            Method::FrozenTool => "Ours w/o tool optimization",
            Method::Retrieval => "Retrieval",
            Method::Meshy => "Meshy (offline shapes)",
            Method::NoTextTo3d => "Ours w/o text-to-3D",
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
            Method::FrozenTool | Method::Retrieval | Method::Meshy => {
                Some(OptimiseOptions { freeze_tool: true, ..base.clone() })
            }
            Method::NoTool | Method::Ours | Method::NoTextTo3d => Some(base.clone()),
        }
    }
}

/// Where a method starts on a task.
#[derive(Debug, Clone)]
pub struct Start {
    pub candidate: Candidate,
    /// The designer's proposal, for methods with a tool.
    pub design: Option<designers::Design>,
    /// The meshes of the tool's `mesh` parts (empty when it has none).
    pub meshes: tool::MeshLibrary,
    /// What chose the tool, for the reader: the retrieval match or the mesh's shape.
    pub note: String,
}

/// Box of the Meshy baseline's mesh part, metres: a hand tool's working end.
pub const MESHY_PART: [f64; 3] = [0.15, 0.08, 0.05];

/// The starting candidate of `method` on `task`, meshes made with the offline shapes.
pub fn start(task: &TaskSpec, method: Method, build: &tool::BuildOptions) -> Result<Start, String> {
    start_with(task, method, build, &designers::shapes::OfflineShapes::default())
}

/// The starting candidate of `method` on `task`: the offline designer's tool (built with
/// `build`), a retrieved tool, or a text-to-3D tool whose mesh `meshes` makes, with the
/// offline planner's plan for it; or the gripper-only plan.
pub fn start_with(
    task: &TaskSpec,
    method: Method,
    build: &tool::BuildOptions,
    meshes: &dyn tool::MeshSource,
) -> Result<Start, String> {
    if method == Method::NoTool {
        return Ok(Start {
            candidate: Candidate { tool: None, plan: no_tool_plan(task) },
            design: None,
            meshes: tool::MeshLibrary::default(),
            note: "the gripper alone".into(),
        });
    }
    let (design, note) = match method {
        Method::Retrieval => {
            let (picked, score) = designers::retrieval::retrieve(task);
            let note = format!("retrieved '{}' (BM25 {score:.2})", picked.name);
            (baseline_design(task, picked.tool, &note)?, note)
        }
        Method::Meshy => {
            let prompt = format!("a tool for {}", task.goal.trim_end_matches('.').to_lowercase());
            let note = designers::shapes::choose(&prompt).describe();
            (baseline_design(task, meshy_tool(&prompt), &note)?, note)
        }
        _ => {
            let design = designers::design(task).map_err(|e| e.to_string())?;
            if method == Method::NoTextTo3d
                && let Some(i) = design.tool.parts.iter().position(|p| p.geom == tool::Geom::Mesh)
            {
                return Err(format!(
                    "parts[{i}]: a mesh part, and this method uses primitives only"
                ));
            }
            let note = design.rationale.clone();
            (design, note)
        }
    };
    let library = tool::MeshLibrary::resolve(&design.tool, meshes)?;
    let mut design = design;
    let built = tool::build(&design.tool, &library, build)
        .map_err(|e| format!("the designed tool does not build: {e}"))?;
    if let Ok(grasp) = designers::offline::grasp_of(&design.tool, &built) {
        design.grasp = grasp;
    }
    if matches!(method, Method::Retrieval | Method::Meshy) {
        // Laid on the ground at the slot as it was built (handle along X), 2 mm up.
        design.tool.placement.euler = [0.0; 3];
        design.tool.placement.pos[2] = 0.002 - built.report.aabb.min.z;
    }
    let plan = initial_plan(task, &ToolShape::of(&built, &design.tool.placement));
    Ok(Start {
        candidate: Candidate { tool: Some(design.tool.clone()), plan },
        design: Some(design),
        meshes: library,
        note,
    })
}

/// The Meshy baseline's tool: the mesh for `prompt` on the +X end of a cylinder handle, a
/// thin stem through it.
fn meshy_tool(prompt: &str) -> tool::ToolDesign {
    use tool::{Align, Assembly, Face, Geom, Node, Part, Placement};
    let handle = Part {
        name: "handle".into(),
        geom: Geom::Cylinder,
        parameters: vec![designers::offline::HANDLE_RADIUS, designers::offline::HANDLE_LENGTH],
        prompt: String::new(),
        is_graspable: true,
    };
    let mesh = Part {
        name: "generated".into(),
        geom: Geom::Mesh,
        parameters: MESHY_PART.to_vec(),
        prompt: prompt.into(),
        is_graspable: false,
    };
    // A stem along the mesh's box, through its middle, joins the handle to whatever the mesh
    // has there (a funnel or a bowl has nothing at the centre of its end face).
    let stem = Part {
        name: "stem".into(),
        geom: Geom::Cylinder,
        parameters: vec![0.006, MESHY_PART[0]],
        prompt: String::new(),
        is_graspable: false,
    };
    let along_x =
        |n: &str| Node::Rotate { euler: [0.0, 90.0, 0.0], of: Box::new(Node::Ref(n.into())) };
    let handle_x = along_x("handle");
    tool::ToolDesign {
        name: "meshy baseline".into(),
        parts: vec![handle, stem, mesh],
        assembly: Assembly {
            nodes: Default::default(),
            root: Node::Attach {
                base: Box::new(handle_x),
                part: Box::new(Node::Union(vec![Node::Ref("generated".into()), along_x("stem")])),
                face: Face::PosX,
                align: [Align::Center, Align::Center],
                offset: [0.0; 2],
                gap: -designers::offline::SINK,
            },
        },
        placement: Placement::default(),
    }
}

/// A baseline's tool as a design at the task's tool slot.
fn baseline_design(
    task: &TaskSpec,
    mut t: tool::ToolDesign,
    note: &str,
) -> Result<designers::Design, String> {
    t.placement.pos = task.tool.spawn;
    // A placeholder until the tool is built (a mesh part needs its mesh first): the handle
    // at the origin, as every baseline tool has it.
    let grasp = designers::GraspHint {
        center: [0.0; 3],
        axis: [1.0, 0.0, 0.0],
        diameter: 2.0 * designers::offline::HANDLE_RADIUS,
        length: designers::offline::HANDLE_LENGTH,
    };
    Ok(designers::Design {
        tool: t,
        affordance: task
            .affordances
            .first()
            .copied()
            .ok_or("affordances: must name at least one")?,
        rationale: format!("Baseline: {note}"),
        grasp,
    })
}
