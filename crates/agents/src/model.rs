//! The model-backed agents of the paper's first two stages: a proposer that writes a tool
//! design, a critic that looks at its renders and answers DONE or asks for changes, and a
//! tool user that writes the plan. Each speaks through a [`ChatClient`]; what a model
//! writes is data, parsed and checked here, never executed.
//!
//! A reply that is not JSON, fails the design's validation, does not build, or is cut off by
//! the token limit goes back to the model with the reasons, up to [`Limits::repairs`] times;
//! after that the agent fails with the last reasons. Transport trouble (429, 5xx, timeouts)
//! is the client's to retry. Nothing here panics on what a model writes.

use std::collections::BTreeSet;

use glam::DVec3;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use sim::Action;
use tasks::TaskSpec;
use tasks::task::TOOL;
use tool::{BuildOptions, BuiltTool, MeshSource, ToolDesign};

use crate::chat::{ChatClient, ChatError, Content, Message, Reply, Schema, parse_json_reply};
use crate::prompts;
use crate::transcript::{Budget, Transcript};
use designers::offline::{GRIPPER_OPENING, GraspHint, grasp_of};

/// How many times an agent may be sent back to mend a reply, and how many critic rounds a
/// design gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Limits {
    #[serde(default = "default_repairs")]
    pub repairs: u32,
    #[serde(default = "default_rounds")]
    pub rounds: u32,
}

fn default_repairs() -> u32 {
    3
}
fn default_rounds() -> u32 {
    6
}

impl Default for Limits {
    fn default() -> Self {
        Limits { repairs: default_repairs(), rounds: default_rounds() }
    }
}

/// A rendered picture with its view's name.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedPng {
    pub name: String,
    pub png: Vec<u8>,
}

/// Renders of a built tool for the critic: the five named views, in order.
pub trait Views {
    fn views(&self, tool: &ToolDesign, built: &BuiltTool) -> Result<Vec<NamedPng>, String>;
}

/// The critic's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "verdict", content = "changes")]
pub enum Verdict {
    Done,
    Revise(Vec<String>),
}

/// One proposer -> critic round.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Round {
    pub design: ToolDesign,
    pub rationale: String,
    pub verdict: Verdict,
    /// Replies the proposer was sent back to mend in this round.
    pub repairs: u32,
}

/// What the designer loop hands back.
#[derive(Debug, Clone)]
pub struct Designed {
    /// The last round's design: the one the critic passed, or the last at the round cap.
    pub tool: ToolDesign,
    pub rationale: String,
    pub grasp: GraspHint,
    pub built: BuiltTool,
    pub rounds: Vec<Round>,
    /// Whether the critic said DONE (not stopped by the round cap).
    pub accepted: bool,
}

/// Why an agent produced nothing usable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgentError {
    #[error("{role}: {error}")]
    Chat { role: String, error: ChatError },
    #[error("{role}: still invalid after {repairs} repairs: {errors}")]
    Invalid { role: String, repairs: u32, errors: String },
    #[error("rendering the tool for the critic failed: {0}")]
    Views(String),
}

/// The three agents of one job.
#[derive(Debug, Clone)]
pub struct ModelAgents {
    pub proposer: ChatClient,
    pub critic: ChatClient,
    pub tool_user: ChatClient,
    pub limits: Limits,
    pub build: BuildOptions,
    pub transcript: Transcript,
    /// The job's budget, shared by the three clients.
    pub budget: Budget,
}

/// A reply checked against an agent's rules, or the reasons it fails them.
type Checked<T> = Result<T, Vec<String>>;

impl ModelAgents {
    /// Ask, check, and send back for repair until the reply passes `check` or the repairs
    /// run out. `conversation` keeps the exchange (so the next round continues it).
    fn ask<T>(
        &self,
        client: &ChatClient,
        conversation: &mut Vec<Message>,
        schema: &Schema,
        mut check: impl FnMut(Value) -> Checked<T>,
    ) -> Result<(T, u32), AgentError> {
        let chat = |error: ChatError| AgentError::Chat { role: client.role.clone(), error };
        let mut last = Vec::new();
        for repair in 0..=self.limits.repairs {
            let problems = match client.complete(conversation, Some(schema)) {
                Ok(Reply { content, .. }) => {
                    conversation.push(Message::assistant(content.clone()));
                    match parse_json_reply(&content) {
                        Ok(value) => match check(value) {
                            Ok(t) => return Ok((t, repair)),
                            Err(problems) => problems,
                        },
                        Err(e) => vec![e.to_string()],
                    }
                }
                Err(ChatError::CutOff { max_tokens, partial }) => {
                    conversation.push(Message::assistant(partial));
                    vec![format!(
                        "the reply was cut off at the {max_tokens}-token limit; answer again, \
                         shorter (fewer parts, no prose)"
                    )]
                }
                Err(e) => return Err(chat(e)),
            };
            self.transcript.note(&client.role, "rejected", &problems);
            conversation.push(Message::user(prompts::repair(&problems)));
            last = problems;
        }
        Err(AgentError::Invalid {
            role: client.role.clone(),
            repairs: self.limits.repairs,
            errors: last.join("; "),
        })
    }

    /// The proposer -> critic loop: to DONE or the round cap.
    pub fn design(
        &self,
        task: &TaskSpec,
        meshes: &dyn MeshSource,
        views: &dyn Views,
    ) -> Result<Designed, AgentError> {
        let mut conversation = vec![
            Message::system(prompts::proposer_system()),
            Message::user(prompts::task_brief(task)),
        ];
        let schema = Schema { name: "tool_proposal".into(), schema: proposal_schema() };
        let mut rounds = Vec::new();
        let rounds_cap = self.limits.rounds.max(1);
        for round in 1..=rounds_cap {
            let ((tool, rationale, built, grasp), repairs) =
                self.ask(&self.proposer, &mut conversation, &schema, |v| {
                    check_proposal(v, meshes, &self.build)
                })?;
            let pictures = views.views(&tool, &built).map_err(AgentError::Views)?;
            let verdict = self.critique(task, &tool, &built, &pictures)?;
            self.transcript.note("critic", "verdict", &verdict);
            rounds.push(Round {
                design: tool.clone(),
                rationale: rationale.clone(),
                verdict: verdict.clone(),
                repairs,
            });
            match verdict {
                Verdict::Done => {
                    return Ok(Designed { tool, rationale, grasp, built, rounds, accepted: true });
                }
                Verdict::Revise(changes) if round == rounds_cap => {
                    self.transcript.note("critic", "round cap reached", &changes);
                    return Ok(Designed { tool, rationale, grasp, built, rounds, accepted: false });
                }
                Verdict::Revise(changes) => {
                    conversation.push(Message::user(prompts::revise(&changes)));
                }
            }
        }
        unreachable!("the loop returns in its last round")
    }

    /// The critic's verdict on one built design from its renders.
    pub fn critique(
        &self,
        task: &TaskSpec,
        tool: &ToolDesign,
        built: &BuiltTool,
        pictures: &[NamedPng],
    ) -> Result<Verdict, AgentError> {
        let mut content = vec![Content::Text(prompts::critic_brief(task, tool, built))];
        for p in pictures {
            content.push(Content::Text(format!("View '{}':", p.name)));
            content.push(Content::Png { name: p.name.clone(), bytes: p.png.clone() });
        }
        let mut conversation = vec![
            Message::system(prompts::critic_system()),
            Message { role: crate::chat::Role::User, content },
        ];
        let schema = Schema { name: "critique".into(), schema: verdict_schema() };
        let (verdict, _) = self.ask(&self.critic, &mut conversation, &schema, check_verdict)?;
        Ok(verdict)
    }

    /// The tool user's plan for the placed tool in the task's scene.
    pub fn plan(
        &self,
        task: &TaskSpec,
        placed: &PlacedTool,
        picture: Option<&NamedPng>,
    ) -> Result<Vec<Action>, AgentError> {
        let mut content = vec![Content::Text(prompts::tool_user_brief(task, placed))];
        if let Some(p) = picture {
            content.push(Content::Text(format!("The scene with the tool, view '{}':", p.name)));
            content.push(Content::Png { name: p.name.clone(), bytes: p.png.clone() });
        }
        let mut conversation = vec![
            Message::system(prompts::tool_user_system()),
            Message { role: crate::chat::Role::User, content },
        ];
        let names = scene_names(task);
        let schema = Schema { name: "plan".into(), schema: plan_schema() };
        let (plan, _) =
            self.ask(&self.tool_user, &mut conversation, &schema, |v| check_plan(&v, &names))?;
        Ok(plan)
    }
}

/// The objects a plan may grasp: the scene's and the tool.
pub fn scene_names(task: &TaskSpec) -> BTreeSet<String> {
    let mut names: BTreeSet<String> = task.scene.objects.iter().map(|o| o.name.clone()).collect();
    names.insert(TOOL.into());
    names
}

/// The built tool where its placement puts it, as the tool user is told of it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlacedTool {
    /// The handle's centre in the scene, metres.
    pub grip: [f64; 3],
    /// The handle's long axis in the scene (a unit vector); the fingers close across it.
    pub handle_axis: [f64; 3],
    pub handle_diameter: f64,
    /// The placed tool's bounding box in the scene.
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub euler: [f64; 3],
}

impl PlacedTool {
    pub fn of(built: &BuiltTool, grasp: &GraspHint, placement: &tool::Placement) -> PlacedTool {
        let r = geometry::rotation_from_euler_degrees(placement.euler);
        // The built mesh is already scaled by the placement; only its pose is left.
        let at = DVec3::from(placement.pos);
        let place = |p: DVec3| at + r * p;
        let b = built.report.aabb;
        let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        for i in 0..8 {
            let corner = DVec3::new(
                if i & 1 == 0 { b.min.x } else { b.max.x },
                if i & 2 == 0 { b.min.y } else { b.max.y },
                if i & 4 == 0 { b.min.z } else { b.max.z },
            );
            let p = place(corner);
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let round = |v: DVec3| (v * 1e4).round().to_array().map(|x| x / 1e4);
        PlacedTool {
            grip: round(place(built.grip())),
            handle_axis: round((r * DVec3::from(grasp.axis)).normalize_or_zero()),
            handle_diameter: grasp.diameter,
            lo: round(lo),
            hi: round(hi),
            euler: placement.euler,
        }
    }
}

// ---- reply schemas and checks ----------------------------------------------------------

/// `{"rationale": string, "design": ToolDesign}`.
pub fn proposal_schema() -> Value {
    let mut design = tool::json_schema();
    let defs = design.as_object_mut().and_then(|o| o.remove("$defs")).unwrap_or(json!({}));
    if let Some(o) = design.as_object_mut() {
        o.remove("$schema");
        o.remove("title");
    }
    json!({
        "type": "object",
        "properties": {
            "rationale": { "type": "string", "description": "Why this tool does the task, one or two sentences." },
            "design": design,
        },
        "required": ["rationale", "design"],
        "additionalProperties": false,
        "$defs": defs,
    })
}

fn check_proposal(
    v: Value,
    meshes: &dyn MeshSource,
    build: &BuildOptions,
) -> Checked<(ToolDesign, String, BuiltTool, GraspHint)> {
    let rationale = v["rationale"].as_str().unwrap_or_default().trim().to_string();
    let mut problems = Vec::new();
    if rationale.is_empty() {
        problems.push("rationale: must be a non-empty string".to_string());
    }
    let Some(design) = v.get("design") else {
        problems.push("design: missing".into());
        return Err(problems);
    };
    let tool = ToolDesign::from_json(&design.to_string())
        .map_err(|e| e.0.iter().map(|d| format!("design.{d}")).collect::<Vec<_>>())?;
    let built = tool::build(&tool, meshes, build).map_err(|e| vec![format!("design: {e}")])?;
    problems.extend(built.report.problems().into_iter().map(|p| format!("design (as built): {p}")));
    let grasp = grasp_of(&tool, &built).map_err(|e| vec![format!("design.{e}")])?;
    if grasp.diameter >= GRIPPER_OPENING {
        problems.push(format!(
            "design.parts: the graspable part is {:.3} m across, the gripper opens to \
             {GRIPPER_OPENING} m",
            grasp.diameter
        ));
    }
    if problems.is_empty() { Ok((tool, rationale, built, grasp)) } else { Err(problems) }
}

/// `{"verdict": "done" | "revise", "changes": [string]}`.
pub fn verdict_schema() -> Value {
    json!({
        "type": "object",
        "properties": {
            "verdict": { "type": "string", "enum": ["done", "revise"] },
            "changes": {
                "type": "array", "items": { "type": "string" },
                "description": "Concrete changes to the design; empty when the verdict is done.",
            },
        },
        "required": ["verdict", "changes"],
        "additionalProperties": false,
    })
}

fn check_verdict(v: Value) -> Checked<Verdict> {
    let changes: Vec<String> = match v.get("changes") {
        None | Some(Value::Null) => Vec::new(),
        Some(Value::Array(items)) => {
            let mut out = Vec::new();
            for (i, item) in items.iter().enumerate() {
                match item.as_str().map(str::trim) {
                    Some(s) if !s.is_empty() => out.push(s.to_string()),
                    _ => return Err(vec![format!("changes[{i}]: must be a non-empty string")]),
                }
            }
            out
        }
        Some(_) => return Err(vec!["changes: must be an array of strings".into()]),
    };
    match v["verdict"].as_str().map(|s| s.trim().to_ascii_lowercase()).as_deref() {
        Some("done") => Ok(Verdict::Done),
        Some("revise") if !changes.is_empty() => Ok(Verdict::Revise(changes)),
        Some("revise") => {
            Err(vec!["changes: a revise verdict must name at least one change".into()])
        }
        Some(other) => Err(vec![format!("verdict: must be 'done' or 'revise', got '{other}'")]),
        None => Err(vec!["verdict: missing (must be 'done' or 'revise')".into()]),
    }
}

/// Most actions a plan may have.
pub const MAX_ACTIONS: usize = 64;
/// Where a plan's points may lie, metres (the Panda's base at the origin).
pub const WORKSPACE: ([f64; 3], [f64; 3]) = ([-1.0, -1.0, -0.05], [1.0, 1.0, 1.2]);

/// `{"actions": [{"kind", "pos", "euler", "obj", "speed", "align"}]}`, flat with nulls so
/// that strict structured output and small local models both manage it. Each kind is its
/// own branch of `anyOf` and says which fields it needs, as [`check_plan`] does: `move` and
/// `line` a `pos` and an `euler`, `grasp` an `euler` and an `obj`, `release` nothing; the
/// rest may be null (a `speed` left null is 0.05 m/s, an `align` left null is false).
pub fn plan_schema() -> Value {
    let vec3 = |nullable: bool| {
        let kind = if nullable { json!(["array", "null"]) } else { json!("array") };
        json!({ "type": kind, "items": { "type": "number" }, "minItems": 3, "maxItems": 3 })
    };
    let scalar = |ty: &str, nullable: bool| json!({ "type": if nullable { json!([ty, "null"]) } else { json!(ty) } });
    // (kind, pos, euler, obj) needed; speed and align are always optional.
    let branch = |kind: &str, pos: bool, euler: bool, obj: bool| {
        json!({
            "type": "object",
            "properties": {
                "kind": { "type": "string", "enum": [kind] },
                "pos": vec3(!pos),
                "euler": vec3(!euler),
                "obj": scalar("string", !obj),
                "speed": scalar("number", true),
                "align": scalar("boolean", true),
            },
            "required": ["kind", "pos", "euler", "obj", "speed", "align"],
            "additionalProperties": false,
        })
    };
    json!({
        "type": "object",
        "properties": {
            "actions": {
                "type": "array",
                "maxItems": MAX_ACTIONS,
                "items": {
                    "anyOf": [
                        branch("move", true, true, false),
                        branch("line", true, true, false),
                        branch("grasp", false, true, true),
                        branch("release", false, false, false),
                    ],
                },
            },
        },
        "required": ["actions"],
        "additionalProperties": false,
    })
}

/// A plan from the tool user's JSON, every action checked: its kind's fields present and
/// finite, points inside [`WORKSPACE`], grasps of objects that exist.
pub fn check_plan(v: &Value, names: &BTreeSet<String>) -> Checked<Vec<Action>> {
    let Some(items) = v.get("actions").and_then(Value::as_array) else {
        return Err(vec!["actions: must be an array".into()]);
    };
    let mut problems = Vec::new();
    if items.is_empty() {
        problems.push("actions: must have at least one action".into());
    }
    if items.len() > MAX_ACTIONS {
        problems.push(format!("actions: {} actions, at most {MAX_ACTIONS}", items.len()));
    }
    let mut plan = Vec::new();
    for (i, a) in items.iter().enumerate() {
        let at = |field: &str| format!("actions[{i}].{field}");
        let vec3 = |field: &str, problems: &mut Vec<String>| -> Option<[f64; 3]> {
            let Some(arr) = a.get(field).and_then(Value::as_array) else {
                problems.push(format!("{}: must be three numbers", at(field)));
                return None;
            };
            let xs: Vec<f64> = arr.iter().filter_map(Value::as_f64).collect();
            if arr.len() != 3 || xs.len() != 3 || xs.iter().any(|x| !x.is_finite()) {
                problems.push(format!("{}: must be three finite numbers", at(field)));
                return None;
            }
            Some([xs[0], xs[1], xs[2]])
        };
        let kind = a.get("kind").and_then(Value::as_str).unwrap_or_default();
        match kind {
            "move" | "line" => {
                let pos = vec3("pos", &mut problems);
                let euler = vec3("euler", &mut problems);
                if let Some(p) = pos {
                    let (lo, hi) = WORKSPACE;
                    if (0..3).any(|k| p[k] < lo[k] || p[k] > hi[k]) {
                        problems.push(format!(
                            "{}: {p:?} is outside the workspace {lo:?}..{hi:?} m",
                            at("pos")
                        ));
                    }
                }
                let speed = match a.get("speed") {
                    None | Some(Value::Null) => 0.05,
                    Some(s) => match s.as_f64() {
                        Some(s) if s > 0.0 && s <= 1.0 => s,
                        _ => {
                            problems.push(format!("{}: must be within (0, 1] m/s", at("speed")));
                            0.05
                        }
                    },
                };
                if let (Some(pos), Some(euler)) = (pos, euler) {
                    plan.push(if kind == "move" {
                        Action::Move { pos, euler }
                    } else {
                        Action::Line { pos, euler, speed }
                    });
                }
            }
            "grasp" => {
                let euler = vec3("euler", &mut problems);
                let obj = a.get("obj").and_then(Value::as_str).unwrap_or_default();
                if !names.contains(obj) {
                    let known: Vec<&str> = names.iter().map(String::as_str).collect();
                    problems.push(format!(
                        "{}: '{obj}' is not an object in the scene (known: {})",
                        at("obj"),
                        known.join(", ")
                    ));
                }
                let align = a.get("align").and_then(Value::as_bool).unwrap_or(false);
                if let Some(euler) = euler {
                    plan.push(Action::Grasp { obj: obj.to_string(), euler, align });
                }
            }
            "release" => plan.push(Action::Release {}),
            other => problems.push(format!(
                "{}: must be one of move, line, grasp, release, got '{other}'",
                at("kind")
            )),
        }
    }
    if problems.is_empty() { Ok(plan) } else { Err(problems) }
}
