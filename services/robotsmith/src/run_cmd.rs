//! `robotsmith run TASK`: the main job on one machine. The offline designer (or, with
//! `--designer model`, the model agents) proposes a tool and its plan, CMA-ES optimises
//! both in simulation, and the run directory gets the tool (STL, OBJ), the designs and
//! plans, the scores per generation (CSV and SVG), the renders, a GIF of the best rollout
//! and a summary (and, from the model designer, its transcript and critic rounds).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use pipeline::{Method, OptimiseOptions, Simulator};
use render::{Colour, Note};
use tasks::TaskSpec;

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// A built-in task (reach, hold_phone, lift_bowl, lift_piggy, dough_calabash,
    /// flatten_dough, cut_dough, fill_bottle, transport_water) or a task file.
    pub task: String,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// CMA-ES generations. The default is a small budget, 13 rollouts in all, so that a
    /// dough task finishes in about ten minutes on a 2-core laptop (a rollout with dough
    /// takes 30-60 s there); the paper's is 50.
    #[arg(long, default_value_t = 2)]
    pub generations: usize,
    /// Candidates per generation (the paper's: 20).
    #[arg(long, default_value_t = 6)]
    pub population: usize,
    /// Optimise on an MPM grid this many times coarser than the task's (about its cube
    /// fewer particles), then score the start and the best on the task's own grid (both
    /// scores are reported). 2 by default, which keeps a dough task within ten minutes here:
    /// a coarse dough rollout takes 20-30 s, a fine one about 90 s. 1 searches on the
    /// task's own grid.
    #[arg(long, default_value_t = 2.0)]
    pub coarse: f64,
    /// Keep the tool as designed and optimise only the plan.
    #[arg(long)]
    pub freeze_tool: bool,
    /// Where to write the run (default: runs/TASK-seedN).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Skip the renders (no GPU or lavapipe needed).
    #[arg(long)]
    pub no_render: bool,
    /// Who designs the tool and plans its use: `offline` (deterministic rules, no model) or
    /// `model` (the proposer, critic and tool-user agents on the configured endpoint).
    #[arg(long, value_enum, default_value_t = Designer::Offline)]
    pub designer: Designer,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Designer {
    Offline,
    Model,
}

/// Simulated seconds between the GIF's frames, how much faster than real time it plays,
/// and its size in pixels.
pub(crate) const GIF_FRAME_SECONDS: f64 = 0.1;
const GIF_SPEEDUP: f64 = 2.0;
const GIF_SIZE: u32 = 320;
/// At most this many frames in the GIF.
const GIF_FRAMES: usize = 120;

pub(crate) fn load_task(name: &str) -> anyhow::Result<TaskSpec> {
    let path = Path::new(name);
    if path.extension().is_some_and(|e| e == "json") || path.exists() {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("failed to read {}", path.display()))?;
        return TaskSpec::from_json(&text)
            .with_context(|| format!("{} is not a valid task", path.display()));
    }
    Ok(TaskSpec::builtin(name)?)
}

/// A line chart of the best score so far per generation, as SVG.
fn scores_svg(best: &[f64]) -> String {
    let (w, h, pad) = (480.0, 240.0, 30.0);
    let n = best.len().max(2) - 1;
    let points: Vec<String> = best
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let x = pad + (w - 2.0 * pad) * i as f64 / n as f64;
            let y = h - pad - (h - 2.0 * pad) * p.clamp(0.0, 1.0);
            format!("{x:.1},{y:.1}")
        })
        .collect();
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <line x1=\"{pad}\" y1=\"{y0}\" x2=\"{x1}\" y2=\"{y0}\" stroke=\"black\"/>\n\
         <line x1=\"{pad}\" y1=\"{pad}\" x2=\"{pad}\" y2=\"{y0}\" stroke=\"black\"/>\n\
         <text x=\"{pad}\" y=\"20\" font-family=\"sans-serif\" font-size=\"12\">best score so far (0..1) per generation</text>\n\
         <polyline fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"2\" points=\"{}\"/>\n</svg>\n",
        points.join(" "),
        y0 = h - pad,
        x1 = w - pad,
    )
}

pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    if args.population < 2 {
        bail!("--population must be at least 2, got {}", args.population);
    }
    let started = Instant::now();
    let task = load_task(&args.task)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/{}-seed{}", task.name, args.seed)));
    std::fs::create_dir_all(&out).with_context(|| format!("failed to create {}", out.display()))?;
    println!("task {}: {}", task.name, task.goal);

    let options = tool::BuildOptions::default();
    let method = if args.freeze_tool { Method::FrozenTool } else { Method::Ours };
    let (design, start, meshes) = match args.designer {
        Designer::Offline => {
            let started_with =
                pipeline::start(&task, method, &options).map_err(anyhow::Error::msg)?;
            let design = started_with.design.context("the offline designer proposed no tool")?;
            println!("offline designer: {}", design.rationale);
            let start = started_with.candidate;
            println!("offline planner: {} actions", start.plan.len());
            (design, start, started_with.meshes)
        }
        Designer::Model => {
            let (design, plan, meshes) = crate::model_cmd::design(&task, &options, &out)?;
            println!("{}", design.rationale);
            println!("tool user: {} actions", plan.len());
            let start = pipeline::Candidate { tool: Some(design.tool.clone()), plan };
            (design, start, meshes)
        }
    };
    let sim = Simulator { meshes, ..Simulator::default() };

    let optimise = OptimiseOptions {
        population: args.population,
        generations: args.generations,
        seed: args.seed,
        freeze_tool: args.freeze_tool,
        ..OptimiseOptions::default()
    };
    println!(
        "optimising: {} generations of {} rollouts on {} threads",
        args.generations,
        args.population,
        rayon::current_num_threads()
    );
    let mut csv = String::from("generation,candidate,score\n");
    tasks::check_coarse(args.coarse).map_err(|rule| anyhow::anyhow!("--coarse {rule}"))?;
    let search_task = task.coarsened(args.coarse);
    if let (Some(a), Some(b)) = (&task.scene.mpm, &search_task.scene.mpm)
        && a.dx != b.dx
    {
        println!(
            "searching on a {:.1} mm MPM grid, scoring on the task's {:.1} mm one",
            b.dx * 1e3,
            a.dx * 1e3
        );
    }
    let result = pipeline::optimise(&search_task, &start, &sim, &optimise, &mut |g, _| {
        for (i, s) in g.scores.iter().enumerate() {
            csv.push_str(&format!("{},{i},{s}\n", g.index));
        }
        println!(
            "  generation {:>3}/{}: best {:.3}, best so far {:.3} ({:.0} s)",
            g.index + 1,
            args.generations,
            g.best,
            g.best_so_far,
            started.elapsed().as_secs_f64()
        );
    })?;
    // The start and the best on the task as written (the search may have used a coarser
    // grid), side by side; the best's rollout again with frames for the GIF (rollouts are
    // deterministic, so it is the one that was scored).
    let filmed = Simulator { frame_every: Some(GIF_FRAME_SECONDS), ..sim.clone() };
    let rescore = pipeline::Rescore::new(&task, &search_task, &start, &result);
    let (initial, best_rollout) = rayon::join(
        || {
            use pipeline::Evaluator;
            rescore.start.then(|| sim.evaluate(&task, &start, args.seed))
        },
        || {
            if rescore.best || !args.no_render {
                Some(filmed.rollout(&task, &result.best, args.seed))
            } else {
                None
            }
        },
    );
    let best_rollout =
        best_rollout.transpose().map_err(|e| anyhow::anyhow!("the best candidate: {e}"))?;
    let (initial, best) =
        rescore.reported(&result, best_rollout.as_ref().map(|r| r.evaluation.clone()), initial);
    println!(
        "initial score {:.3} (search grid {:.3}), best {:.3} (search grid {:.3})",
        initial.score.p, result.initial.score.p, best.score.p, result.best_evaluation.score.p
    );

    let best_tool = result.best.tool.as_ref().context("the best candidate has no tool")?;
    let best_built = tool::build(best_tool, &sim.meshes, &options)
        .map_err(|e| anyhow::anyhow!("the best tool does not build: {e}"))?;
    let json = |v: &dyn erased::Json| v.pretty();
    crate::render_cmd::write_file(&out, "tool.stl", &geometry::io::to_stl(&best_built.mesh))?;
    crate::render_cmd::write_file(
        &out,
        "tool.obj",
        geometry::io::to_obj(&best_built.mesh).as_bytes(),
    )?;
    crate::render_cmd::write_file(&out, "design.json", json(&design.tool).as_bytes())?;
    crate::render_cmd::write_file(&out, "best_design.json", json(best_tool).as_bytes())?;
    crate::render_cmd::write_file(&out, "plan.json", json(&start.plan).as_bytes())?;
    crate::render_cmd::write_file(&out, "best_plan.json", json(&result.best.plan).as_bytes())?;
    let parameters: Vec<serde_json::Value> = result
        .names
        .iter()
        .zip(&result.best_x)
        .map(|(n, x)| serde_json::json!({ "name": n, "normalised": x }))
        .collect();
    crate::render_cmd::write_file(&out, "parameters.json", json(&parameters).as_bytes())?;
    crate::render_cmd::write_file(&out, "scores.csv", csv.as_bytes())?;
    let mut curve: Vec<f64> = vec![result.initial.score.p];
    curve.extend(result.generations.iter().map(|g| g.best_so_far));
    crate::render_cmd::write_file(&out, "scores.svg", scores_svg(&curve).as_bytes())?;
    if !args.no_render {
        let scene = render::tools::tool_scene(&best_built);
        let notes = [
            Note::text(format!("{} for {}", best_built.report.name, task.name)),
            crate::render_cmd::size_note(&scene),
            Note::swatch(Colour::GRASPABLE, "graspable part"),
            Note::swatch(Colour::TOOL, "rest of the tool"),
            crate::render_cmd::grid_note(),
        ];
        crate::render_cmd::write_views(&scene, 512, &notes, &out.join("renders"))?;
        let rollout = best_rollout.as_ref().context("the best rollout was not run")?;
        write_rollout_views(
            &task,
            Some((&best_built, &best_tool.placement)),
            rollout,
            &out,
            &SheetFocus::default(),
        )?;
    }
    let summary = serde_json::json!({
        "task": task.name,
        "designer": match args.designer {
            Designer::Offline => "offline designer (deterministic, no model)",
            Designer::Model => "model designer (proposer, critic and tool user)",
        },
        "method": method.name(),
        "affordance": design.affordance,
        "rationale": design.rationale,
        "seed": args.seed,
        "population": args.population,
        "generations": args.generations,
        "coarse": args.coarse,
        "initial_score": initial.score,
        "best_score": best.score,
        "search_initial_score": result.initial.score,
        "search_best_score": result.best_evaluation.score,
        "success": best.score.success,
        "best_statuses": best.statuses,
        "seconds": started.elapsed().as_secs_f64(),
    });
    crate::render_cmd::write_file(&out, "summary.json", json(&summary).as_bytes())?;
    println!(
        "best score {:.3} ({}), {:.0} s; wrote {}",
        best.score.p,
        if best.score.success { "success" } else { "not a success" },
        started.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

/// Pretty JSON of anything serialisable, behind one object-safe trait.
mod erased {
    pub trait Json {
        fn pretty(&self) -> String;
    }

    impl<T: serde::Serialize> Json for T {
        fn pretty(&self) -> String {
            serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
        }
    }
}

/// The task's scene before and after a rollout (renders/scene_start, renders/scene_end),
/// the rollout as a GIF (rollout.gif) and as twelve stills with their times
/// (rollout_sheet.png). The rollout must have been recorded with frames.
/// What the contact sheet of a rollout shows: a window of time (all of it by default) and,
/// close up, one object (the whole scene by default).
#[derive(Debug, Clone, Default)]
pub(crate) struct SheetFocus {
    pub object: Option<String>,
    pub from: Option<f64>,
    pub to: Option<f64>,
}

pub(crate) fn write_rollout_views(
    task: &TaskSpec,
    built: Option<(&tool::BuiltTool, &tool::Placement)>,
    rollout: &pipeline::Rollout,
    out: &Path,
    focus: &SheetFocus,
) -> anyhow::Result<()> {
    anyhow::ensure!(!rollout.frames.is_empty(), "the rollout was recorded without frames");
    let mesh = rollout.mesh.clone();
    let lookup = |name: &str| match (&mesh, name == tasks::task::TOOL) {
        (Some(m), true) => Some(m.clone()),
        _ => task.mesh(name),
    };
    // The scene as the rollout had it: with the tool only when there was one.
    let scene = match built {
        Some((b, p)) => task.scene_with_tool(Some(b.grip().to_array()), Some((p.pos, p.euler))),
        None => task.scene.clone(),
    };
    let template = render::scenes::SceneTemplate::from_spec(&scene, &lookup)?;
    let initial = template.initial();
    let notes =
        [Note::text(format!("{}: start", task.name)), crate::render_cmd::size_note(&initial)];
    crate::render_cmd::write_views(&initial, 512, &notes, &out.join("renders/scene_start"))?;
    let end = template.snapshot(&rollout.world);
    let notes =
        [Note::text(format!("{}: end of the rollout", task.name)), crate::render_cmd::grid_note()];
    crate::render_cmd::write_views(&end, 512, &notes, &out.join("renders/scene_end"))?;
    let frames: Vec<render::Scene> = rollout.frames.iter().map(|f| template.frame(f)).collect();
    let renderer = render::Renderer::new()?;
    let every = frames.len().div_ceil(GIF_FRAMES).max(1);
    let delay = (every as f64 * GIF_FRAME_SECONDS * 1000.0 / GIF_SPEEDUP) as u32;
    let view = render::View::Iso;
    let gif = render::rollout_gif(&renderer, &frames, view, every, GIF_SIZE, delay)?;
    crate::render_cmd::write_file(out, "rollout.gif", &gif)?;
    // The same rollout as twelve stills with their times, to read at a glance.
    let window: Vec<usize> = (0..frames.len())
        .filter(|&k| {
            let t = rollout.frames[k].time;
            focus.from.is_none_or(|a| t >= a) && focus.to.is_none_or(|b| t <= b)
        })
        .collect();
    anyhow::ensure!(!window.is_empty(), "no frame of the rollout lies in the sheet's window");
    let picked: Vec<usize> =
        (0..12).map(|k| window[k * (window.len() - 1) / 11]).collect::<Vec<_>>();
    // Fitted to the first frame, as the GIF is, or to where the focused object goes.
    let bounds = match &focus.object {
        Some(name) => {
            let mut b = geometry::Aabb::EMPTY;
            for &k in &picked {
                let p = rollout.frames[k]
                    .poses
                    .get(name)
                    .ok_or_else(|| anyhow::anyhow!("the scene has no object '{name}'"))?;
                let at = glam::DVec3::from(p.pos);
                b = b.union(&geometry::Aabb::new(at - 0.08, at + 0.08));
            }
            b
        }
        None => frames[0].aabb(),
    };
    let camera = render::Camera::fit(view, &bounds, 1.0);
    let tiles = picked
        .iter()
        .map(|&k| {
            let t = rollout.frames[k].time;
            Ok((format!("t = {t:.2} s"), renderer.render(&frames[k], &camera, 256, 256)?))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let sheet = render::contact_sheet(&tiles, 4, &[]);
    crate::render_cmd::write_file(out, "rollout_sheet.png", &sheet.to_png()?)?;
    println!("rollout.gif: {} frames, {:.1} s simulated", frames.len(), rollout.world.time);
    Ok(())
}
