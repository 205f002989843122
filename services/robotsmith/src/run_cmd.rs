//! `robotsmith run TASK`: the main job on one machine. The offline designer (or, with
//! `--designer model`, the model agents) proposes a tool and its plan, CMA-ES optimises
//! both in simulation, and the run directory gets the tool (STL, OBJ), the designs and
//! plans, the scores per generation (CSV and SVG), the renders, a GIF of the best rollout
//! and a summary (and, from the model designer, its transcript and critic rounds).

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::progress::Progress;

use anyhow::Context;
use pipeline::{
    Answer, Built, DesignRecord, Designer, Grid, Job, JobOptions, Renders, Rollout, Scored,
    Simulator, Stage, Step,
};
use rayon::prelude::*;
use render::{Colour, Note};
use tasks::TaskSpec;

/// A job's options as flags, for `run` and `submit` alike; the defaults are
/// [`JobOptions`]'s.
#[derive(Debug, Clone, clap::Args)]
pub struct JobArgs {
    #[arg(long, default_value_t = JobOptions::default().seed)]
    pub seed: u64,
    /// CMA-ES generations. The default is a small budget, 13 rollouts in all, so that a
    /// dough task finishes in about ten minutes on a 2-core laptop; the paper's is 50.
    #[arg(long, default_value_t = JobOptions::default().generations)]
    pub generations: u32,
    /// Candidates per generation (the paper's: 20).
    #[arg(long, default_value_t = JobOptions::default().population)]
    pub population: u32,
    /// Search on an MPM grid this many times coarser than the task's (about its cube
    /// fewer particles), then score the start and the best on the task's own grid (both
    /// scores are reported); 1 searches on the task's own grid.
    #[arg(long, default_value_t = JobOptions::default().coarse)]
    pub coarse: f64,
    /// Keep the tool as designed and optimise only the plan.
    #[arg(long)]
    pub freeze_tool: bool,
    /// Skip the renders (no GPU or lavapipe needed).
    #[arg(long)]
    pub no_render: bool,
    /// The method, a row of the paper's tables: no_tool, ours, no_optimiser, frozen_tool,
    /// retrieval, meshy, no_text_to_3d.
    #[arg(long, default_value = "ours", value_parser = pipeline::Method::parse)]
    pub method: pipeline::Method,
    /// CMA-ES's initial step in the normalised search space, within (0, 1].
    #[arg(long, default_value_t = JobOptions::default().sigma0)]
    pub sigma0: f64,
}

impl JobArgs {
    pub fn options(&self) -> JobOptions {
        JobOptions {
            seed: self.seed,
            generations: self.generations,
            population: self.population,
            coarse: self.coarse,
            freeze_tool: self.freeze_tool,
            render: !self.no_render,
            method: self.method,
            sigma0: self.sigma0,
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// A built-in task (reach, hold_phone, lift_bowl, lift_piggy, dough_calabash,
    /// flatten_dough, cut_dough, fill_bottle, transport_water) or a task file.
    pub task: String,
    #[command(flatten)]
    pub job: JobArgs,
    /// Where to write the run (default: runs/TASK-seedN).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Who designs the tool and plans its use: `offline` (deterministic rules, no model) or
    /// `model` (the proposer, critic and tool-user agents on the configured endpoint).
    #[arg(long, value_enum, default_value_t = DesignerArg::Offline)]
    pub designer: DesignerArg,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DesignerArg {
    Offline,
    Model,
}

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

/// The job in this process: designs from the offline designer or the model agents, tools
/// built here, rollouts on this machine's cores, results as files under the run's folder.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let task = load_task(&args.task)?;
    let options = args.job.options();
    let mut job = Job::new(task.clone(), options.clone()).map_err(|e| match e {
        pipeline::JobError::Options(o) => {
            anyhow::anyhow!("--{} {}", o.field.replace('_', "-"), o.rule)
        }
        other => other.into(),
    })?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| format!("runs/{}-seed{}", task.name, options.seed).into());
    std::fs::create_dir_all(&out).with_context(|| format!("failed to create {}", out.display()))?;
    let progress = Progress::new();
    progress.say(format!("task {}: {}", task.name, task.goal));
    let no_renderer = if options.render { probe_renderer(&progress) } else { None };
    let mut local = Local { sim: Simulator::default(), filmed: None, built: None, progress };
    let mut answer = Answer::Next;
    loop {
        answer = match job.next(answer)? {
            Step::Stage(stage) => {
                local.progress.stage(stage);
                if stage == Stage::Optimise {
                    local.optimising(&job);
                }
                Answer::Next
            }
            Step::Design { method } => {
                Answer::Design(Box::new(local.design(args, &task, method, &out)?))
            }
            Step::Build(tool) => Answer::Built(local.build(&tool)),
            Step::Keep(a) => {
                crate::render_cmd::write_file(&out, a.name, &a.bytes)?;
                Answer::Next
            }
            Step::Restore => Answer::Checkpoint(None),
            Step::Score { grid, candidates } => {
                // The renders want the best's rollout on the task as written, with frames.
                let film = options.render && no_renderer.is_none() && grid == Grid::Task;
                Answer::Scores(local.score(job.task_on(grid), film, candidates, options.seed))
            }
            Step::Record(r) => {
                let g = &r.generation;
                local.progress.generation(g.index + 1, options.generations, g.best, g.best_so_far);
                Answer::Next
            }
            Step::Render { tool, best } => Answer::Rendered(match &no_renderer {
                Some(why) => Renders::Not(format!("not rendered: {why}")),
                None => local.render(&task, &tool, &best, options.seed, &out),
            }),
            Step::Done(summary) => {
                let s = &summary;
                let json = serde_json::to_string_pretty(&*summary)?;
                crate::render_cmd::write_file(&out, "summary.json", json.as_bytes())?;
                local.progress.finish();
                println!(
                    "initial score {:.3} (search grid {:.3}), best {:.3} (search grid {:.3})",
                    s.initial_score.p,
                    s.search_initial_score.p,
                    s.best_score.p,
                    s.search_best_score.p
                );
                let verdict = if s.success { "success" } else { "not a success" };
                let seconds = local.progress.seconds();
                println!(
                    "best score {:.3} ({verdict}), {seconds:.0} s; wrote {}",
                    s.best_score.p,
                    out.display()
                );
                return Ok(());
            }
        };
    }
}

/// The renderer tried before any work, so that a machine without one hears it at once
/// (with the package to install) and the run goes on to write everything that needs no
/// pictures: `Some(why)` when there is none.
fn probe_renderer(progress: &Progress) -> Option<String> {
    match render::Renderer::new() {
        Ok(r) => {
            progress.say(format!("renders on {}", r.adapter()));
            None
        }
        Err(e) => {
            progress.say(format!("renders: none this run, {e}; everything else is written"));
            Some(e.to_string())
        }
    }
}

/// What the in-process driver holds between steps.
struct Local {
    sim: Simulator,
    /// The best candidate's rollout on the task as written, with frames, when the report's
    /// rescoring ran it (the render step then films nothing again).
    filmed: Option<(pipeline::Candidate, Rollout)>,
    /// The last tool built, which the render step then shows without building it again.
    built: Option<(tool::ToolDesign, tool::BuiltTool)>,
    progress: Progress,
}

impl Local {
    fn optimising(&self, job: &Job) {
        let o = job.options().optimise();
        let threads = rayon::current_num_threads();
        let say = |line: String| self.progress.say(line);
        match o.generations {
            0 => say(format!("{}: the start alone, no search", job.options().method().name())),
            n => say(format!(
                "optimising: {n} generations of {} rollouts on {threads} threads",
                o.population
            )),
        }
        let (task, search) = (job.task_on(Grid::Task), job.task_on(Grid::Search));
        if let (Some(a), Some(b)) = (&task.scene.mpm, &search.scene.mpm)
            && a.dx != b.dx
        {
            say(format!(
                "searching on a {:.1} mm MPM grid, scoring on the task's {:.1} mm one",
                b.dx * 1e3,
                a.dx * 1e3
            ));
        }
    }

    fn design(
        &mut self,
        args: &RunArgs,
        task: &TaskSpec,
        method: pipeline::Method,
        out: &Path,
    ) -> anyhow::Result<DesignRecord> {
        let build = tool::BuildOptions::default();
        match args.designer {
            DesignerArg::Offline => {
                let start = pipeline::start(task, method, &build).map_err(anyhow::Error::msg)?;
                let say = |line: String| self.progress.say(line);
                say(format!("{} ({}): {}", method.label(), method.name(), start.note));
                say(format!("offline planner: {} actions", start.candidate.plan.len()));
                let record = DesignRecord::offline(&start);
                self.sim.meshes = start.meshes;
                Ok(record)
            }
            DesignerArg::Model => {
                if !matches!(method, pipeline::Method::Ours | pipeline::Method::FrozenTool) {
                    anyhow::bail!(
                        "--designer model designs for ours or frozen_tool, not --method {}",
                        method.name()
                    );
                }
                let (design, plan, meshes) = crate::model_cmd::design(task, &build, out)?;
                self.progress.say(&design.rationale);
                self.progress.say(format!("tool user: {} actions", plan.len()));
                self.sim.meshes = meshes;
                let candidate = pipeline::Candidate { tool: Some(design.tool.clone()), plan };
                let note = design.rationale.clone();
                Ok(DesignRecord {
                    proposal: Some(design),
                    candidate,
                    note,
                    designer: Designer::Model,
                })
            }
        }
    }

    fn build(&mut self, tool: &tool::ToolDesign) -> Result<Built, String> {
        let built =
            tool::build(tool, &self.sim.meshes, &self.sim.build).map_err(|e| e.to_string())?;
        let files = Built::of(&built);
        self.built = Some((tool.clone(), built));
        Ok(files)
    }

    /// The candidates' rollouts in parallel, each deterministic; the report's best filmed
    /// when the renders will want its frames.
    fn score(
        &mut self,
        task: &TaskSpec,
        film: bool,
        candidates: Vec<(String, Result<pipeline::Candidate, String>)>,
        seed: u64,
    ) -> Vec<Scored> {
        use pipeline::Evaluator;
        let filmed = Simulator {
            frame_every: Some(render_service::film::FRAME_SECONDS),
            ..self.sim.clone()
        };
        let what = match candidates.first().map(|c| c.0.as_str()) {
            Some("initial") => "the start".to_string(),
            Some(k) if k.starts_with("report") => "the report".to_string(),
            Some(k) => {
                let g = k.strip_prefix('g').and_then(|k| k.split(':').next());
                let g = g.and_then(|g| g.parse::<usize>().ok()).unwrap_or(0);
                format!("generation {}", g + 1)
            }
            None => String::new(),
        };
        self.progress.rollouts(candidates.len(), &what);
        let progress = &self.progress;
        let scored: Vec<(Scored, Option<(pipeline::Candidate, Rollout)>)> = candidates
            .into_par_iter()
            .map(|(key, candidate)| {
                let c = match candidate {
                    Ok(c) => c,
                    Err(reason) => return (Scored::failed(reason), None),
                };
                let began = Instant::now();
                let scored = |e| {
                    progress.rolled_out();
                    Scored::rolled_out(e, Some(began.elapsed().as_secs_f64()))
                };
                if film && key == "report:best" {
                    match filmed.rollout(task, &c, seed) {
                        Ok(r) => (scored(r.evaluation.clone()), Some((c, r))),
                        Err(e) => (scored(pipeline::Evaluation::failed(e)), None),
                    }
                } else {
                    (scored(self.sim.evaluate(task, &c, seed)), None)
                }
            })
            .collect();
        scored
            .into_iter()
            .map(|(s, f)| {
                if f.is_some() {
                    self.filmed = f;
                }
                s
            })
            .collect()
    }

    /// The best tool's five views, the scene before and after its rollout, the rollout as
    /// a GIF and a contact sheet; a renderer that fails (no GPU, no lavapipe) is said in the
    /// summary and the run goes on.
    fn render(
        &mut self,
        task: &TaskSpec,
        tool: &tool::ToolDesign,
        best: &pipeline::Candidate,
        seed: u64,
        out: &Path,
    ) -> Renders {
        match self.try_render(task, tool, best, seed, out) {
            Ok(names) => Renders::Views(names),
            Err(e) => {
                eprintln!("warning: not rendered: {e:#}");
                Renders::Not(format!("not rendered: {e:#}"))
            }
        }
    }

    fn try_render(
        &mut self,
        task: &TaskSpec,
        tool: &tool::ToolDesign,
        best: &pipeline::Candidate,
        seed: u64,
        out: &Path,
    ) -> anyhow::Result<Vec<String>> {
        // The job built the best tool just before this step.
        let built = match self.built.take() {
            Some((design, built)) if design == *tool => built,
            _ => tool::build(tool, &self.sim.meshes, &self.sim.build)
                .map_err(|e| anyhow::anyhow!("the best tool does not build: {e}"))?,
        };
        let scene = render::tools::tool_scene(&built);
        let notes = [
            Note::text(format!("{} for {}", built.report.name, task.name)),
            crate::render_cmd::size_note(&scene),
            Note::swatch(Colour::GRASPABLE, "graspable part"),
            Note::swatch(Colour::TOOL, "rest of the tool"),
            crate::render_cmd::grid_note(),
        ];
        crate::render_cmd::write_views(&scene, 512, &notes, &out.join("renders"))?;
        let rollout = match self.filmed.take() {
            Some((c, r)) if c == *best => r,
            _ => {
                let filmed = Simulator {
                    frame_every: Some(render_service::film::FRAME_SECONDS),
                    ..self.sim.clone()
                };
                filmed
                    .rollout(task, best, seed)
                    .map_err(|e| anyhow::anyhow!("the best candidate: {e}"))?
            }
        };
        write_rollout_views(task, &rollout, out, &SheetFocus::default())?;
        let views = render::View::ALL.iter().map(|v| format!("renders/{}.png", v.name())).collect();
        Ok(views)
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
    rollout: &Rollout,
    out: &Path,
    focus: &SheetFocus,
) -> anyhow::Result<()> {
    let film = render_service::film::Film::of(task, rollout).map_err(anyhow::Error::msg)?;
    let template = &film.template;
    let initial = template.initial();
    let notes =
        [Note::text(format!("{}: start", task.name)), crate::render_cmd::size_note(&initial)];
    crate::render_cmd::write_views(&initial, 512, &notes, &out.join("renders/scene_start"))?;
    let end = template.snapshot(&rollout.world);
    let notes =
        [Note::text(format!("{}: end of the rollout", task.name)), crate::render_cmd::grid_note()];
    crate::render_cmd::write_views(&end, 512, &notes, &out.join("renders/scene_end"))?;
    let frames = &film.frames;
    let renderer = render::Renderer::new()?;
    let view = render::View::Iso;
    crate::render_cmd::write_file(out, "rollout.gif", &film.gif(&renderer)?)?;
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
