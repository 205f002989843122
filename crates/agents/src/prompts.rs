//! The words the agents are given: what each is for, the task and scene as data, the tool
//! representation and the action API, and the messages that send a reply back for repair.
//! Written for this project (the paper's templates show what they carry, not how to say it).

use serde_json::json;
use tasks::TaskSpec;
use tool::{BuiltTool, ToolDesign};

use crate::model::{MAX_ACTIONS, PlacedTool, WORKSPACE};
use designers::offline::GRIPPER_OPENING;

/// The robot as every agent is told of it.
fn robot_facts() -> String {
    format!(
        "The robot is a Franka Emika Panda arm whose base stands at the origin; z points up, \
         the ground is z = 0, lengths are metres and angles degrees. Its parallel gripper opens \
         to {GRIPPER_OPENING} m between 2 cm wide fingers and holds only by friction, so a \
         held thing must be light and held near its centre of mass. Pointing straight down \
         the gripper works comfortably within about 0.6 m of the base, and reaches 0.85 m at \
         most."
    )
}

pub fn proposer_system() -> String {
    format!(
        "You design a rigid, 3D-printable tool that a robot will hold to do a manipulation \
         task it cannot do with its bare gripper. {robot}\n\n\
         A design is JSON data in three parts. `parts`: named primitives, each a `geom` with \
         `parameters` in metres (cube [sx, sy, sz]; ball [radius]; cylinder [radius, height] \
         along z; ring [radius, thickness] in the xy plane; tube [outer_radius, length, \
         thickness] along z; cone [bottom_radius, top_radius, height] along z; mesh [lx, ly, \
         lz], a text-to-3D shape from its `prompt`). `assembly`: a tree whose nodes are \
         objects with one key: `ref` (a part or a named node), `move`, `rotate`, `rescale`, \
         `rotate_to_align`, `union`, `subtract`, and `attach`, which sets a part against a \
         face of its base's bounding box and keeps it there when sizes change; prefer \
         `attach` to raw offsets. `placement`: where the tool's origin stands in the scene at \
         the start and how it is turned.\n\n\
         Rules a good design keeps: exactly one part is graspable, a handle thinner than the \
         gripper's opening (3 cm across suits it) and about 10 cm long, with nothing in the \
         fingers' way; every part touches the rest, so the tool prints as one piece; walls are \
         at least 4 mm thick; the tool is as small and as simple as the task allows, sized \
         from the scene's dimensions; it is placed resting on the ground or on a support, \
         clear of every object, and within the robot's comfortable reach unless it is meant \
         to sit where it works (a funnel in a bottle's mouth).\n\n\
         Answer with JSON only: {{\"rationale\": one or two sentences on how the tool does \
         the task, \"design\": the design}}.",
        robot = robot_facts()
    )
}

/// The task and its scene as data.
pub fn task_brief(task: &TaskSpec) -> String {
    let scene = json!({
        "objects": task.scene.objects,
        "assets": task.assets,
        "materials": task.scene.mpm.as_ref().map(|m| &m.bodies),
        "metric": task.metric,
        "tool_slot": task.tool,
        "affordance_hints": task.affordances,
    });
    format!(
        "Task '{}': {}\n\nThe scene, as data (objects named `asset:NAME` are the procedural \
         assets described under `assets`; `materials` are the dough or water boxes; \
         `tool_slot` is a free spot for the tool and its mass):\n{}",
        task.name,
        task.goal,
        serde_json::to_string_pretty(&scene).unwrap_or_default()
    )
}

pub fn repair(problems: &[String]) -> String {
    let list: Vec<String> = problems.iter().map(|p| format!("- {p}")).collect();
    format!(
        "That reply cannot be used:\n{}\nAnswer again with the whole JSON, corrected.",
        list.join("\n")
    )
}

pub fn revise(changes: &[String]) -> String {
    let list: Vec<String> = changes.iter().map(|c| format!("- {c}")).collect();
    format!(
        "A reviewer looked at renders of the built tool and asks for these changes:\n{}\n\
         Answer with the whole revised design, as before.",
        list.join("\n")
    )
}

pub fn critic_system() -> String {
    format!(
        "You review a tool designed for a robot task, from renders of the built tool and its \
         design data. {robot} Judge whether the tool as built would do the task: is the \
         working part the right shape and size for the scene, is there one clear handle the \
         gripper can close on, is everything connected into one printable piece, is it no \
         bigger or heavier than it needs to be. If it would work, answer \
         {{\"verdict\": \"done\", \"changes\": []}}. Otherwise answer {{\"verdict\": \
         \"revise\", \"changes\": [...]}} with concrete edits (which part, which size, to \
         what), not general advice. JSON only.",
        robot = robot_facts()
    )
}

pub fn critic_brief(task: &TaskSpec, tool: &ToolDesign, built: &BuiltTool) -> String {
    let r = &built.report;
    let size = r.aabb.extents();
    let wall = r.wall_thickness.map_or("unknown".to_string(), |w| format!("{:.1} mm", w * 1e3));
    format!(
        "{}\n\nThe design:\n{}\n\nAs built: {:.3} x {:.3} x {:.3} m, {} triangles, \
         {} piece(s), thinnest wall {wall}. The five renders follow, named by view.",
        task_brief(task),
        tool.to_json(),
        size.x,
        size.y,
        size.z,
        r.faces,
        r.topology.components,
    )
}

pub fn tool_user_system() -> String {
    let (lo, hi) = WORKSPACE;
    format!(
        "You plan how a robot uses a tool. {robot}\n\nA plan is a list of at most \
         {MAX_ACTIONS} actions, each an object with the fields kind, pos, euler, obj, speed \
         and align (null where a kind has no use for one):\n\
         - move: the gripper's centre point goes to `pos` with the hand at `euler` (extrinsic \
           XYZ degrees; [180, 0, yaw] points the fingers straight down), along a path planned \
           around obstacles;\n\
         - line: the same, along a straight line at `speed` m/s (default 0.05), for pressing, \
           cutting, pushing and pouring, meant to meet what is in the way;\n\
         - grasp: close the fingers on object `obj` (the tool is named \"tool\") with the hand \
           near `euler`; with `align` true the moves that follow make up for the object \
           slipping in the hand;\n\
         - release: open the fingers.\n\
         Points lie within {lo:?}..{hi:?} m. Grasp the tool by its handle, do the task with \
         it, and lift clear before the end. Answer with JSON only: {{\"actions\": [...]}}.",
        robot = robot_facts()
    )
}

pub fn tool_user_brief(task: &TaskSpec, placed: &PlacedTool) -> String {
    format!(
        "{}\n\nThe tool stands in the scene as built and placed:\n{}",
        task_brief(task),
        serde_json::to_string_pretty(placed).unwrap_or_default()
    )
}
