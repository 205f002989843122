//! `robotsmith bench tasks`: the paper's evaluation protocol. Each method runs `trials`
//! independent trials (seeds 0..trials) on each task; a trial's score is its best P, and
//! a task's row is P_best (best of the trials) and SR (trials with P > 0.8). Printed and
//! written as Markdown and CSV in the layout of the paper's Table 1, with its published
//! rows beside ours.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, bail};
use pipeline::{Candidate, Evaluation, Evaluator, Method, OptimiseOptions, Simulator};
use tasks::TaskSpec;

#[derive(Debug, Clone, clap::Args)]
pub struct TasksArgs {
    /// Tasks to run, comma-separated (default: all nine).
    #[arg(long, value_delimiter = ',')]
    tasks: Vec<String>,
    /// Trials per task and method (the paper's: 8).
    #[arg(long)]
    trials: Option<usize>,
    /// Methods, comma-separated: no_tool, ours, no_optimiser, frozen_tool (the default
    /// four), and the baselines retrieval, meshy (offline shapes) and no_text_to_3d.
    #[arg(long, value_delimiter = ',')]
    methods: Vec<String>,
    /// Candidates per generation (the paper's: 20).
    #[arg(long)]
    population: Option<usize>,
    /// CMA-ES generations (the paper's: 50).
    #[arg(long)]
    generations: Option<usize>,
    /// CMA-ES's initial step in the normalised search space (0.15: 6 cm on a move).
    #[arg(long, default_value_t = 0.15)]
    sigma0: f64,
    /// A reduced budget that finishes in about 18 minutes on a 2-core laptop: one trial,
    /// one generation of two candidates, the MPM grid coarsened twice.
    #[arg(long)]
    quick: bool,
    /// Run the dough and water tasks on an MPM grid this many times coarser than their own
    /// (default: 2 with --quick, else 1).
    #[arg(long)]
    coarse: Option<f64>,
    /// Where to write table.md, table.csv and trials.csv (default: runs/bench-tasks).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The paper's Table 1 (P_best, SR in %) and Table 2 overall rows, for reference.
const PAPER: [(&str, [(f64, f64); 10]); 4] = [
    (
        "No Tool",
        [
            (0.00, 0.0),
            (0.09, 0.0),
            (0.33, 0.0),
            (0.00, 0.0),
            (0.56, 0.0),
            (0.24, 0.0),
            (0.82, 25.0),
            (0.08, 0.0),
            (0.00, 0.0),
            (0.24, 2.8),
        ],
    ),
    (
        "Retrieval",
        [
            (0.09, 0.0),
            (0.84, 25.0),
            (0.30, 0.0),
            (1.00, 25.0),
            (0.21, 0.0),
            (0.56, 0.0),
            (1.00, 37.5),
            (0.12, 0.0),
            (0.67, 12.5),
            (0.53, 11.1),
        ],
    ),
    (
        "Meshy",
        [
            (0.69, 0.0),
            (0.99, 67.5),
            (0.13, 0.0),
            (1.00, 25.0),
            (0.93, 25.0),
            (1.00, 12.5),
            (0.86, 37.5),
            (0.85, 25.0),
            (0.00, 0.0),
            (0.72, 21.4),
        ],
    ),
    (
        "Ours",
        [
            (0.93, 50.0),
            (0.95, 75.0),
            (1.00, 50.0),
            (1.00, 87.5),
            (0.84, 25.0),
            (1.00, 62.5),
            (0.95, 37.5),
            (0.87, 37.5),
            (0.89, 25.0),
            (0.94, 50.0),
        ],
    ),
];

/// The paper's Table 2 (overall P_best, SR in %) for the ablations.
const PAPER_ABLATIONS: [(&str, f64, f64); 2] =
    [("Ours w/o optimizer", 0.28, 5.0), ("Ours w/o tool optimization", 0.67, 32.0)];

/// Rollouts are deterministic, so a candidate scored once (the start every method with a
/// tool shares) need not be rolled out again.
struct Cached<'a> {
    inner: &'a dyn Evaluator,
    seen: Mutex<HashMap<String, Evaluation>>,
}

impl Evaluator for Cached<'_> {
    fn evaluate(&self, task: &TaskSpec, candidate: &Candidate, seed: u64) -> Evaluation {
        let key = format!(
            "{}|{seed}|{}",
            task.name,
            serde_json::to_string(candidate).unwrap_or_default()
        );
        if let Some(e) = self.seen.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return e;
        }
        let e = self.inner.evaluate(task, candidate, seed);
        if let Ok(mut m) = self.seen.lock() {
            m.insert(key, e.clone());
        }
        e
    }
}

/// One trial's outcome.
struct Trial {
    task: String,
    method: Method,
    seed: u64,
    initial: f64,
    best: f64,
    rollouts: usize,
    seconds: f64,
}

fn pct(x: f64) -> String {
    format!("{x:.1} %")
}

pub fn tasks(args: &TasksArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let (trials, population, generations) = if args.quick {
        (args.trials.unwrap_or(1), args.population.unwrap_or(2), args.generations.unwrap_or(1))
    } else {
        (args.trials.unwrap_or(8), args.population.unwrap_or(20), args.generations.unwrap_or(50))
    };
    if trials == 0 || trials > 1000 {
        bail!("--trials must be within 1..=1000, got {trials}");
    }
    if population < 2 {
        bail!("--population must be at least 2, got {population}");
    }
    if args.sigma0.is_nan() || args.sigma0 <= 0.0 || args.sigma0 > 1.0 {
        bail!("--sigma0 must be within (0, 1], got {}", args.sigma0);
    }
    let names: Vec<String> = if args.tasks.is_empty() {
        tasks::task::BUILTIN.iter().map(|s| s.to_string()).collect()
    } else {
        args.tasks.clone()
    };
    let tasks = names
        .iter()
        .map(|n| crate::run_cmd::load_task(n).with_context(|| format!("--tasks: '{n}'")))
        .collect::<anyhow::Result<Vec<TaskSpec>>>()?;
    let coarse = args.coarse.unwrap_or(if args.quick { 2.0 } else { 1.0 });
    tasks::check_coarse(coarse).map_err(|rule| anyhow::anyhow!("--coarse {rule}"))?;
    let tasks: Vec<TaskSpec> = tasks.iter().map(|t| t.coarsened(coarse)).collect();
    let methods: Vec<Method> = if args.methods.is_empty() {
        Method::DEFAULT.to_vec()
    } else {
        args.methods
            .iter()
            .map(|m| Method::parse(m).map_err(|e| anyhow::anyhow!("--methods: {e}")))
            .collect::<anyhow::Result<_>>()?
    };
    println!(
        "bench tasks: {} tasks x {} methods x {trials} trials, CMA-ES {population} x \
         {generations}, MPM grid coarsened x{coarse}, {} threads",
        tasks.len(),
        methods.len(),
        rayon::current_num_threads()
    );
    let simulator = Simulator::default();
    let build = tool::BuildOptions::default();
    // Tasks run side by side, one per thread, so that a core does not wait while another
    // runs a generation's last rollout alone; the material tasks, the longest, go first.
    // Within a task the methods run in turn and share rollouts (the start of ours is the
    // start of its ablations), and every rollout is deterministic, so the numbers do not
    // depend on the order.
    let mut order: Vec<usize> = (0..tasks.len()).collect();
    order.sort_by_key(|&i| tasks[i].scene.mpm.is_none());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done: Mutex<Vec<(usize, anyhow::Result<Vec<Trial>>)>> = Mutex::new(Vec::new());
    let run_task = |task: &TaskSpec| -> anyhow::Result<Vec<Trial>> {
        let mut trials_of_task = Vec::new();
        let mut starts = Vec::new();
        let mut meshes = tool::MeshLibrary::default();
        for &method in &methods {
            let start = pipeline::start(task, method, &build)
                .map_err(|e| anyhow::anyhow!("{} / {}: {e}", task.name, method.name()))?;
            if matches!(method, Method::Retrieval | Method::Meshy) {
                println!("  {:<16} {:<13} {}", task.name, method.name(), start.note);
            }
            meshes = meshes.merged(&start.meshes);
            starts.push(start);
        }
        let simulator = Simulator { meshes, ..simulator.clone() };
        let cached = Cached { inner: &simulator, seen: Mutex::new(HashMap::new()) };
        for (&method, start) in methods.iter().zip(&starts) {
            for seed in 0..trials as u64 {
                let t0 = Instant::now();
                let base = OptimiseOptions {
                    population,
                    generations,
                    seed,
                    sigma0: args.sigma0,
                    ..Default::default()
                };
                let (initial, best, rollouts) = match method.options(&base) {
                    None => {
                        let e = cached.evaluate(task, &start.candidate, seed);
                        (e.score.p, e.score.p, 1)
                    }
                    Some(options) => {
                        let r = pipeline::optimise(
                            task,
                            &start.candidate,
                            &cached,
                            &options,
                            &mut |_, _| {},
                        )?;
                        let n = 1 + r.generations.iter().map(|g| g.scores.len()).sum::<usize>();
                        (r.initial.score.p, r.best_evaluation.score.p, n)
                    }
                };
                let seconds = t0.elapsed().as_secs_f64();
                println!(
                    "  {:<16} {:<13} seed {seed}: initial {initial:.3}, best {best:.3} \
                     ({rollouts} rollouts, {seconds:.0} s; {:.0} s in all)",
                    task.name,
                    method.name(),
                    started.elapsed().as_secs_f64()
                );
                trials_of_task.push(Trial {
                    task: task.name.clone(),
                    method,
                    seed,
                    initial,
                    best,
                    rollouts,
                    seconds,
                });
            }
        }
        Ok(trials_of_task)
    };
    rayon::scope(|scope| {
        for _ in 0..rayon::current_num_threads().min(tasks.len()) {
            scope.spawn(|_| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(&i) = order.get(k) else { break };
                    let outcome = run_task(&tasks[i]);
                    if let Ok(mut d) = done.lock() {
                        d.push((i, outcome));
                    }
                }
            });
        }
    });
    let mut done = done.into_inner().map_err(|_| anyhow::anyhow!("a task's thread panicked"))?;
    done.sort_by_key(|(i, _)| *i);
    let mut results: Vec<Trial> = Vec::new();
    for (_, outcome) in done {
        results.extend(outcome?);
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs/bench-tasks"));
    std::fs::create_dir_all(&out).with_context(|| format!("failed to create {}", out.display()))?;
    let mut trials_csv = String::from("task,method,seed,initial,best,success,rollouts,seconds\n");
    for t in &results {
        trials_csv.push_str(&format!(
            "{},{},{},{},{},{},{},{:.1}\n",
            t.task,
            t.method.name(),
            t.seed,
            t.initial,
            t.best,
            t.best > tasks::metric::SUCCESS,
            t.rollouts,
            t.seconds
        ));
    }
    crate::render_cmd::write_file(&out, "trials.csv", trials_csv.as_bytes())?;
    let (markdown, csv) = table(&names, &methods, &results, trials, population, generations);
    crate::render_cmd::write_file(&out, "table.md", markdown.as_bytes())?;
    crate::render_cmd::write_file(&out, "table.csv", csv.as_bytes())?;
    println!("\n{markdown}");
    println!("{:.0} s in all; wrote {}", started.elapsed().as_secs_f64(), out.display());
    Ok(())
}

/// One row of the table in both forms: P_best / SR per task, then overall ("-" where a
/// cell is missing).
fn row(
    md: &mut String,
    csv: &mut String,
    md_label: &str,
    csv_label: &str,
    cells: &[Option<(f64, f64)>],
    overall: Option<(f64, f64)>,
) {
    md.push_str(&format!("| {md_label} |"));
    csv.push_str(csv_label);
    for c in cells.iter().chain([&overall]) {
        match c {
            Some((p, sr)) => {
                md.push_str(&format!(" {p:.2} / {} |", pct(*sr)));
                csv.push_str(&format!(",{p:.4},{sr:.1}"));
            }
            None => {
                md.push_str(" - |");
                csv.push_str(",,");
            }
        }
    }
    md.push('\n');
    csv.push('\n');
}

/// P_best and SR (%) of a method on a task, from its trials.
fn cell(results: &[Trial], task: &str, method: Method) -> Option<(f64, f64)> {
    let scores: Vec<f64> =
        results.iter().filter(|t| t.task == task && t.method == method).map(|t| t.best).collect();
    if scores.is_empty() {
        return None;
    }
    let best = scores.iter().copied().fold(0.0, f64::max);
    let sr = 100.0 * scores.iter().filter(|&&p| p > tasks::metric::SUCCESS).count() as f64
        / scores.len() as f64;
    Some((best, sr))
}

fn table(
    names: &[String],
    methods: &[Method],
    results: &[Trial],
    trials: usize,
    population: usize,
    generations: usize,
) -> (String, String) {
    let paper_columns: Vec<Option<usize>> =
        names.iter().map(|n| tasks::task::BUILTIN.iter().position(|b| b == n)).collect();
    let mut md = format!(
        "P_best / SR per task: {trials} trial(s) per cell, CMA-ES population {population} x \
         {generations} generations (the paper: 8 trials, 20 x 50). Rows marked (paper) are \
         the paper's Table 1 and Table 2, for reference.\n\n| method |"
    );
    for n in names {
        md.push_str(&format!(" {n} |"));
    }
    md.push_str(" overall |\n|---|");
    md.push_str(&"---|".repeat(names.len() + 1));
    md.push('\n');
    let mut csv = String::from("method,source");
    for n in names {
        csv.push_str(&format!(",{n}_p_best,{n}_sr"));
    }
    csv.push_str(",overall_p_best,overall_sr\n");
    for &m in methods {
        let cells: Vec<Option<(f64, f64)>> = names.iter().map(|n| cell(results, n, m)).collect();
        let done: Vec<(f64, f64)> = cells.iter().flatten().copied().collect();
        let overall = (!done.is_empty()).then(|| {
            let n = done.len() as f64;
            (done.iter().map(|c| c.0).sum::<f64>() / n, done.iter().map(|c| c.1).sum::<f64>() / n)
        });
        row(&mut md, &mut csv, m.label(), &format!("{},ours", m.name()), &cells, overall);
    }
    for (label, paper) in PAPER {
        let picked: Vec<Option<(f64, f64)>> =
            paper_columns.iter().map(|c| c.map(|k| paper[k])).collect();
        let csv_label = format!("{label},paper");
        row(&mut md, &mut csv, &format!("{label} (paper)"), &csv_label, &picked, Some(paper[9]));
    }
    for (label, p, sr) in PAPER_ABLATIONS {
        let none = vec![None; names.len()];
        let csv_label = format!("{label},paper");
        row(&mut md, &mut csv, &format!("{label} (paper)"), &csv_label, &none, Some((p, sr)));
    }
    md.push_str("\nOverall is the mean over the tasks run here (the paper's, over its nine).\n");
    (md, csv)
}
