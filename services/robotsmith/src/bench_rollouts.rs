//! `robotsmith bench rollouts`: what one rollout costs, task by task, split by stage (tool
//! build, hulls, scene, planning, grasp trials, rigid steps, MPM substeps, metric), for the
//! offline start and for a search candidate, on one thread, after what a process makes once
//! (the scene's assets, their convex pieces), which is timed apart; whether each task meets
//! the round's goals for a rollout's cost; and what the paper's budget of 20 x 50 rollouts
//! would take on this machine's cores.

use anyhow::bail;
use pipeline::{Method, OptimiseOptions, Optimiser, Simulator};
use sim::profile::{self, Profile, Stage};

/// The seven rigid and dough tasks; the water tasks are measured when named.
const DEFAULT_TASKS: [&str; 7] = [
    "reach",
    "hold_phone",
    "lift_bowl",
    "lift_piggy",
    "flatten_dough",
    "cut_dough",
    "dough_calabash",
];

#[derive(Debug, Clone, clap::Args)]
pub struct RolloutsArgs {
    /// Tasks to measure, comma-separated (default: the seven rigid and dough tasks).
    #[arg(long, value_delimiter = ',')]
    tasks: Vec<String>,
    /// Roll out on an MPM grid this many times coarser than the task's (1 to 4).
    #[arg(long, default_value_t = 1.0)]
    coarse: f64,
    /// Print the results as one JSON object on the last line.
    #[arg(long)]
    json: bool,
}

/// The most a search candidate may cost, as a multiple of the offline start's rollout.
const SEARCH_OVER_START: f64 = 1.5;

/// The round's goal for one rollout of the offline start on one thread, seconds, by what
/// the task simulates: rigid bodies 0.5 s; dough 8 s on its own grid and 2 s at
/// `--coarse 2`; water (the particle fluid, never coarsened) 60 s. None where no goal was
/// set (dough at `--coarse 3` or 4).
fn start_goal(task: &tasks::TaskSpec, coarse: f64) -> Option<f64> {
    let Some(mpm) = &task.scene.mpm else { return Some(0.5) };
    if mpm.bodies.iter().any(|b| b.material == "water") {
        return Some(60.0);
    }
    if coarse == 1.0 {
        Some(8.0)
    } else if coarse == 2.0 {
        Some(2.0)
    } else {
        None
    }
}

/// "met" or "NOT met".
fn verdict(met: bool) -> &'static str {
    if met { "met" } else { "NOT met" }
}

/// One rollout's cost.
#[derive(Debug, Clone, serde::Serialize)]
struct Measured {
    wall_s: f64,
    simulated_s: f64,
    score: f64,
    stages: Profile,
    /// Each action's end time and, when it failed, why.
    actions: Vec<(f64, String)>,
}

fn measure(
    sim: &Simulator,
    task: &tasks::TaskSpec,
    candidate: &pipeline::Candidate,
    seed: u64,
) -> anyhow::Result<Measured> {
    // The clock starts before the stages and stops after them, so they add up to at most it.
    let started = std::time::Instant::now();
    profile::start();
    let rollout = sim.rollout(task, candidate, seed);
    let stages = profile::finish();
    let wall_s = started.elapsed().as_secs_f64();
    let rollout = rollout.map_err(anyhow::Error::msg)?;
    Ok(Measured {
        wall_s,
        simulated_s: rollout.world.time,
        score: rollout.evaluation.score.p,
        stages,
        actions: rollout
            .evaluation
            .statuses
            .iter()
            .map(|s| (s.time, if s.ok { "ok".into() } else { s.reason.clone() }))
            .collect(),
    })
}

pub fn rollouts(args: &RolloutsArgs) -> anyhow::Result<()> {
    tasks::check_coarse(args.coarse).map_err(|rule| anyhow::anyhow!("--coarse {rule}"))?;
    let names: Vec<String> = if args.tasks.is_empty() {
        DEFAULT_TASKS.iter().map(|s| s.to_string()).collect()
    } else {
        args.tasks.clone()
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let options = OptimiseOptions::default();
    let budget = options.population * options.generations;
    // One thread, as each rollout of a search runs (one per core).
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    println!(
        "rollouts: one rollout of the offline start and of a first-generation search candidate (default options, seed {}), 1 thread, MPM grid x{}; wall seconds by stage",
        options.seed, args.coarse
    );
    let header: Vec<String> =
        Stage::ALL.iter().map(|s| format!("{:>w$}", s.name(), w = width(*s))).collect();
    println!(
        "  {:<15} {:<9} {:>7} {:>7} {:>6} {} {:>8}",
        "task",
        "rollout",
        "wall s",
        "sim s",
        "score",
        header.join(" "),
        "actions"
    );
    let mut rows = Vec::new();
    let mut projected = 0.0;
    for name in &names {
        let task = crate::run_cmd::load_task(name)?.coarsened(args.coarse);
        let start = pipeline::start(&task, Method::Ours, &tool::BuildOptions::default())
            .map_err(anyhow::Error::msg)?;
        let sim = Simulator { meshes: start.meshes.clone(), ..Simulator::default() };
        let (once_s, first, candidate) = pool.install(|| -> anyhow::Result<_> {
            // What a process makes once and every later rollout reuses (the scene's assets,
            // a mesh object's convex pieces): built here, timed apart from the rollouts.
            let started = std::time::Instant::now();
            sim::World::with_meshes(&task.scene, &|n: &str| task.scene_mesh(n))
                .map_err(|e| anyhow::anyhow!("{name}: the scene does not build: {e}"))?;
            let once_s = started.elapsed().as_secs_f64();
            let first = measure(&sim, &task, &start.candidate, options.seed)?;
            // The search's first proposal, as `robotsmith run` would make it.
            let initial = pipeline::Evaluation::failed("not scored".into());
            let mut optimiser = Optimiser::new(&start.candidate, initial, &options)?;
            let proposal = optimiser.ask().into_iter().next();
            let candidate = match proposal.map(|p| p.candidate) {
                Some(Ok(c)) => Some(measure(&sim, &task, &c, options.seed)?),
                Some(Err(reason)) => bail!("{name}: the first proposal does not decode: {reason}"),
                None => None,
            };
            Ok((once_s, first, candidate))
        })?;
        println!(
            "  {name:<15} {:<9} {once_s:>7.2}  (the scene's assets and convex pieces, made once per process)",
            "once"
        );
        for (label, m) in
            std::iter::once(("start", &first)).chain(candidate.iter().map(|c| ("search", c)))
        {
            let stages: Vec<String> = Stage::ALL
                .iter()
                .map(|s| format!("{:>w$.3}", m.stages.get(*s), w = width(*s)))
                .collect();
            let ok = m.actions.iter().filter(|(_, r)| r == "ok").count();
            println!(
                "  {:<15} {:<9} {:>7.2} {:>7.2} {:>6.3} {} {:>5}/{:<2}",
                name,
                label,
                m.wall_s,
                m.simulated_s,
                m.score,
                stages.join(" "),
                ok,
                m.actions.len()
            );
            if let Some((t, why)) = m.actions.iter().find(|(_, r)| r != "ok") {
                println!("  {:<15} {:<9} first failed action, at {t:.2} s: {why}", "", "");
            }
        }
        let per_rollout = candidate.as_ref().map_or(first.wall_s, |c| c.wall_s);
        let trial_s = (budget as f64 * per_rollout + first.wall_s) / cores as f64 + once_s;
        projected += trial_s;
        let ratio = candidate.as_ref().map(|c| c.wall_s / first.wall_s);
        let goal = start_goal(&task, args.coarse);
        let start_met = goal.map(|g| first.wall_s < g);
        let ratio_met = ratio.map(|r| r <= SEARCH_OVER_START);
        let mut said = Vec::new();
        if let (Some(goal), Some(met)) = (goal, start_met) {
            said.push(format!(
                "start {:.2} s, goal under {goal} s: {}",
                first.wall_s,
                verdict(met)
            ));
        }
        if let (Some(r), Some(met)) = (ratio, ratio_met) {
            said.push(format!(
                "search {r:.2}x the start, goal at most {SEARCH_OVER_START}x: {}",
                verdict(met)
            ));
        }
        if !said.is_empty() {
            println!("  {:<15} {:<9} {}", "", "goals", said.join("; "));
        }
        rows.push(serde_json::json!({
            "task": name,
            "once_per_process_s": once_s,
            "start": first,
            "search": candidate,
            "search_over_start": ratio,
            "start_goal_s": goal,
            "start_meets_goal": start_met,
            "search_meets_ratio": ratio_met,
            "projected_trial_s": trial_s,
        }));
    }
    println!(
        "projected: the paper's budget ({} x {}) for one trial of each, on {cores} core(s), one rollout a core: {:.1} min in all",
        options.population,
        options.generations,
        projected / 60.0
    );
    if args.json {
        let json = serde_json::json!({
            "coarse": args.coarse,
            "cores": cores,
            "budget": budget,
            "tasks": rows,
            "projected_s": projected,
        });
        println!("{json}");
    }
    Ok(())
}

/// A stage's column: as wide as its name, and at least a figure's 8 characters.
fn width(stage: Stage) -> usize {
    stage.name().len().max(8)
}
