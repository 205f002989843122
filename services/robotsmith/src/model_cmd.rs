//! The model-backed designer on the command line: `robotsmith run TASK --designer model`
//! (proposer -> critic rounds over the tool's renders, then the tool user's plan) and
//! `robotsmith doctor` (what is configured, and whether the endpoint answers).

use std::path::Path;
use std::time::Instant;

use agents::chat::{ChatClient, Message, Schema};
use agents::model::{PlacedTool, Verdict};
use agents::{AgentsConfig, Budget, NamedPng, Transcript, Views};
use anyhow::Context;
use serde_json::json;
use tasks::TaskSpec;
use tool::{BuiltTool, ToolDesign};

/// What to say when `--designer model` finds no endpoint.
const NOT_CONFIGURED: &str = "no model endpoint is configured: set ROBOTSMITH_MODEL_BASE_URL \
    and ROBOTSMITH_MODEL (and ROBOTSMITH_MODEL_API_KEY for a hosted API), or write \
    robotsmith.toml as the README shows; `robotsmith doctor` checks it";

/// The five named views of a built tool, as the critic sees them (and the run keeps them,
/// one folder per round).
struct Rendered<'a> {
    renderer: render::Renderer,
    out: &'a Path,
    round: std::cell::Cell<u32>,
}

impl Views for Rendered<'_> {
    fn views(&self, _tool: &ToolDesign, built: &BuiltTool) -> Result<Vec<NamedPng>, String> {
        self.round.set(self.round.get() + 1);
        let dir = self.out.join(format!("rounds/{}", self.round.get()));
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let scene = render::tools::tool_scene(built);
        let views =
            render::render_views(&self.renderer, &scene, 512, 512).map_err(|e| e.to_string())?;
        let mut out = Vec::new();
        for (view, image) in views {
            let png = image.to_png().map_err(|e| e.to_string())?;
            let path = dir.join(format!("{}.png", view.name()));
            std::fs::write(&path, &png).map_err(|e| format!("{}: {e}", path.display()))?;
            out.push(NamedPng { name: view.name().into(), png });
        }
        Ok(out)
    }
}

/// The model designer's tool and the tool user's plan for `task`; the transcript, each
/// round's renders and the critic's verdicts go to `out`.
pub fn design(
    task: &TaskSpec,
    build: &tool::BuildOptions,
    out: &Path,
) -> anyhow::Result<(agents::Design, Vec<sim::Action>, tool::MeshLibrary)> {
    let config = AgentsConfig::from_env()?.context(NOT_CONFIGURED)?;
    println!(
        "model designer: {} at {} (from {})",
        config.model.model,
        config.model.base_url,
        config.sources.join(", ")
    );
    let transcript = Transcript::append(&out.join("transcript.jsonl"))
        .with_context(|| format!("failed to open {}/transcript.jsonl", out.display()))?;
    let agents = config.agents(transcript, *build)?;
    let views = Rendered { renderer: render::Renderer::new()?, out, round: Default::default() };
    // Mesh parts from Meshy when it has a key, else from the offline shapes.
    let offline_shapes = agents::shapes::OfflineShapes::default();
    let meshy = match agents::meshy::MeshyConfig::from_env() {
        Some(c) => Some(agents::meshy::Meshy::new(c, &out.join("meshy"))?),
        None => None,
    };
    let meshes: &dyn tool::MeshSource = match &meshy {
        Some(m) => {
            println!("text-to-3D: Meshy at {}", m.config.base_url);
            m
        }
        None => {
            println!(
                "text-to-3D: offline shapes (no MESHY_API_KEY; a mesh part's prompt picks a procedural shape)"
            );
            &offline_shapes
        }
    };
    let designed = agents.design(task, meshes, &views)?;
    let library = tool::MeshLibrary::resolve(&designed.tool, meshes).map_err(anyhow::Error::msg)?;
    for c in offline_shapes.choices() {
        println!("  {}", c.describe());
    }
    for (i, r) in designed.rounds.iter().enumerate() {
        match &r.verdict {
            Verdict::Done => println!("  round {}: critic says DONE", i + 1),
            Verdict::Revise(c) => {
                println!("  round {}: critic asks for {} changes", i + 1, c.len())
            }
        }
    }
    if !designed.accepted {
        println!(
            "  the round cap ({}) came before DONE; using the last design",
            agents.limits.rounds
        );
    }
    crate::render_cmd::write_file(
        out,
        "critic.json",
        serde_json::to_string_pretty(&designed.rounds)?.as_bytes(),
    )?;
    let placed = PlacedTool::of(&designed.built, &designed.grasp, &designed.tool.placement);
    let picture = scene_picture(task, &designed.built, &designed.tool.placement)?;
    let plan = agents.plan(task, &placed, Some(&picture))?;
    let spent = agents.budget.spent();
    println!(
        "model designer: {} calls, {} + {} tokens{}, ${:.4}",
        spent.calls,
        spent.prompt_tokens,
        spent.completion_tokens,
        if spent.estimated { " (some estimated)" } else { "" },
        spent.usd
    );
    let design = agents::Design {
        tool: designed.tool,
        affordance: task.affordances.first().copied().context("the task names no affordance")?,
        rationale: format!("Model designer ({}): {}", config.model.model, designed.rationale),
        grasp: designed.grasp,
    };
    Ok((design, plan, library))
}

/// The task's scene with the placed tool, from the iso view, for the tool user.
fn scene_picture(
    task: &TaskSpec,
    built: &BuiltTool,
    placement: &tool::Placement,
) -> anyhow::Result<NamedPng> {
    let scene =
        task.scene_with_tool(Some(built.grip().to_array()), Some((placement.pos, placement.euler)));
    let mesh = built.mesh.clone();
    let lookup = |name: &str| {
        if name == tasks::task::TOOL { Some(mesh.clone()) } else { task.mesh(name) }
    };
    let template = render::scenes::SceneTemplate::from_spec(&scene, &lookup)?;
    let renderer = render::Renderer::new()?;
    let image = renderer.render_view(&template.initial(), render::View::Iso, 512, 512)?;
    Ok(NamedPng { name: "iso".into(), png: image.to_png()? })
}

/// `robotsmith doctor`: what is configured, and one small structured call to each role's
/// model.
pub fn doctor() -> anyhow::Result<()> {
    let config = match AgentsConfig::from_env()? {
        Some(c) => c,
        None => {
            println!("designer: offline (deterministic; {NOT_CONFIGURED})");
            return Ok(());
        }
    };
    println!("endpoint: {} (from {})", config.model.base_url, config.sources.join(", "));
    println!("api key:  {}", if config.model.api_key.is_some() { "set" } else { "none" });
    let mut failed = 0;
    for role in ["proposer", "critic", "tool_user"] {
        let c = config.client_config(role);
        let client = ChatClient::new(c.clone(), role, Transcript::none(), Budget::unlimited())?;
        let schema = Schema {
            name: "ping".into(),
            schema: json!({
                "type": "object",
                "properties": { "ok": { "type": "boolean" } },
                "required": ["ok"],
                "additionalProperties": false,
            }),
        };
        // The critic must see pictures: it gets one.
        let mut ask = Message::user("Reply with {\"ok\": true}.");
        if role == "critic" {
            let png = render::Image::filled(16, 16, render::Colour::TOOL).to_png()?;
            ask.content.push(agents::chat::Content::Png { name: "swatch".into(), bytes: png });
        }
        let started = Instant::now();
        match client.complete_json(&[ask], &schema) {
            Ok((v, reply)) => println!(
                "{role:<9} {}: answers in {:.1} s, JSON {} ({}), {} tokens",
                c.model,
                started.elapsed().as_secs_f64(),
                if v["ok"] == true { "as asked" } else { "parsed but not as asked" },
                if client.uses_json_object() { "json_object mode" } else { "strict json_schema" },
                reply.usage.prompt_tokens + reply.usage.completion_tokens,
            ),
            Err(e) => {
                failed += 1;
                println!("{role:<9} {}: FAILED: {e}", c.model);
            }
        }
    }
    anyhow::ensure!(failed == 0, "{failed} of 3 roles failed");
    Ok(())
}
