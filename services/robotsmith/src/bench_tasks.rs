//! `robotsmith bench tasks`: the paper's evaluation protocol. Each method runs `trials`
//! independent trials (seeds 0..trials) on each task; a trial's score is its best P, and
//! a task's row is P_best (best of the trials) and SR (trials with P > 0.8). Printed and
//! written as Markdown and CSV in the layout of the paper's Table 1, with its published
//! rows beside ours. Every trial is a [`pipeline::Job`]: run here (rollouts on this
//! machine's cores, shared by a task's methods) or, with `--orchestrator`, submitted to
//! running services, so the protocol spreads over a fleet of sim workers; both give the
//! same table for the same seeds.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, bail};
use pipeline::{
    Answer, Built, Candidate, DesignRecord, Evaluation, Evaluator, Job, JobOptions, Method,
    Renders, Scored, Simulator, Step, Summary,
};
use rayon::prelude::*;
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
    /// Submit every trial as a job to the orchestrator at this gRPC address and collect
    /// the results, instead of running them here.
    #[arg(long)]
    orchestrator: Option<String>,
    /// The services' shared token (default: $ROBOTSMITH_SERVICE_TOKEN).
    #[arg(long, env = "ROBOTSMITH_SERVICE_TOKEN", hide_env_values = true)]
    service_token: Option<String>,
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
        // The task's whole document: the search's coarser grid is another task.
        let task_json = serde_json::to_string(task).unwrap_or_default();
        let key = format!(
            "{}|{:016x}|{seed}|{}",
            task.name,
            fnv(&[task_json.as_bytes()]),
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
    let options = |method: Method, seed: u64| JobOptions {
        seed,
        generations: generations as u32,
        population: population as u32,
        coarse,
        freeze_tool: false,
        render: false,
        method,
        sigma0: args.sigma0,
    };
    let results = match &args.orchestrator {
        Some(url) => {
            on_fleet(url, args.service_token.as_deref(), &tasks, &methods, trials, &options)?
        }
        None => in_process(&tasks, &methods, trials, &options, started)?,
    };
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

/// A trial's row from its job's summary; `rollouts` are the candidates its search scored
/// (the start and every generation's).
fn trial(summary: &Summary, generations_run: usize, seconds: f64) -> Trial {
    Trial {
        task: summary.task.clone(),
        method: summary.method,
        seed: summary.seed,
        initial: summary.initial_score.p,
        best: summary.best_score.p,
        rollouts: 1 + generations_run * summary.population as usize,
        seconds,
    }
}

/// Every trial as a job in this process. Tasks run side by side, one per thread, so that a
/// core does not wait while another runs a generation's last rollout alone; the material
/// tasks, the longest, go first. Within a task the methods run in turn and share rollouts
/// (the start of ours is the start of its ablations); every rollout is deterministic, so
/// the numbers do not depend on the order.
fn in_process(
    tasks: &[TaskSpec],
    methods: &[Method],
    trials: usize,
    options: &(dyn Fn(Method, u64) -> JobOptions + Sync),
    started: Instant,
) -> anyhow::Result<Vec<Trial>> {
    let build = tool::BuildOptions::default();
    let mut order: Vec<usize> = (0..tasks.len()).collect();
    order.sort_by_key(|&i| tasks[i].scene.mpm.is_none());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done: Mutex<Vec<(usize, anyhow::Result<Vec<Trial>>)>> = Mutex::new(Vec::new());
    let run_task = |task: &TaskSpec| -> anyhow::Result<Vec<Trial>> {
        let mut starts = Vec::new();
        let mut meshes = tool::MeshLibrary::default();
        for &method in methods {
            let start = pipeline::start(task, method, &build)
                .map_err(|e| anyhow::anyhow!("{} / {}: {e}", task.name, method.name()))?;
            if matches!(method, Method::Retrieval | Method::Meshy) {
                println!("  {:<16} {:<13} {}", task.name, method.name(), start.note);
            }
            meshes = meshes.merged(&start.meshes);
            starts.push(start);
        }
        let simulator = Simulator { meshes, ..Simulator::default() };
        let cached = Cached { inner: &simulator, seen: Mutex::new(HashMap::new()) };
        let mut out = Vec::new();
        for (&method, start) in methods.iter().zip(&starts) {
            for seed in 0..trials as u64 {
                let t0 = Instant::now();
                let (summary, generations) =
                    drive(task, options(method, seed), start, &simulator, &cached)?;
                let t = trial(&summary, generations, t0.elapsed().as_secs_f64());
                println!(
                    "  {:<16} {:<13} seed {seed}: initial {:.3}, best {:.3} ({} rollouts, \
                     {:.0} s; {:.0} s in all)",
                    task.name,
                    method.name(),
                    t.initial,
                    t.best,
                    t.rollouts,
                    t.seconds,
                    started.elapsed().as_secs_f64()
                );
                out.push(t);
            }
        }
        Ok(out)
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
    let mut results = Vec::new();
    for (_, outcome) in done {
        results.extend(outcome?);
    }
    Ok(results)
}

/// One trial's job, answered in this process: the method's start as the design, tools
/// built here, rollouts through the task's cache. Its summary and the generations it ran.
fn drive(
    task: &TaskSpec,
    options: JobOptions,
    start: &pipeline::Start,
    simulator: &Simulator,
    cached: &Cached,
) -> anyhow::Result<(Summary, usize)> {
    let seed = options.seed;
    let mut job = Job::new(task.clone(), options)?;
    let (mut answer, mut generations) = (Answer::Next, 0);
    loop {
        answer = match job.next(answer)? {
            Step::Design { .. } => Answer::Design(Box::new(DesignRecord::offline(start))),
            Step::Build(tool) => Answer::Built(
                tool::build(&tool, &simulator.meshes, &simulator.build)
                    .map(|b| Built::of(&b))
                    .map_err(|e| e.to_string()),
            ),
            Step::Restore => Answer::Checkpoint(None),
            Step::Score { grid, candidates } => {
                let on = job.task_on(grid);
                Answer::Scores(
                    candidates
                        .into_par_iter()
                        .map(|(_, c)| match c {
                            Ok(c) => Scored::rolled_out(cached.evaluate(on, &c, seed), None),
                            Err(reason) => Scored::failed(reason),
                        })
                        .collect(),
                )
            }
            Step::Record(_) => {
                generations += 1;
                Answer::Next
            }
            Step::Render { .. } => Answer::Rendered(Renders::Not("not rendered: a bench".into())),
            Step::Stage(_) | Step::Keep(_) => Answer::Next,
            Step::Done(summary) => return Ok((*summary, generations)),
        };
    }
}

/// Every trial as a job on running services: all submitted first (each under a key of its
/// task, method, seed and options, so a bench run again finds its finished jobs), then
/// followed to their ends in turn.
fn on_fleet(
    url: &str,
    token: Option<&str>,
    tasks: &[TaskSpec],
    methods: &[Method],
    trials: usize,
    options: &dyn Fn(Method, u64) -> JobOptions,
) -> anyhow::Result<Vec<Trial>> {
    use rpc::v1::orchestrator_client::OrchestratorClient;
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    runtime.block_on(async {
        let channel = tonic::transport::Channel::from_shared(url.to_string())
            .with_context(|| format!("--orchestrator '{url}' is not a URL"))?
            .connect()
            .await
            .with_context(|| format!("no orchestrator at {url}"))?;
        let token = rpc::ServiceToken::new(token)?;
        let mut client = OrchestratorClient::with_interceptor(channel, token);
        let mut submitted = Vec::new();
        for task in tasks {
            let task_json = serde_json::to_string(task)?;
            for &method in methods {
                for seed in 0..trials as u64 {
                    let options = options(method, seed);
                    let key = format!(
                        "bench:{}:{}:{seed}:{:016x}",
                        task.name,
                        method.name(),
                        fnv(&[task_json.as_bytes(), serde_json::to_string(&options)?.as_bytes()])
                    );
                    let request = rpc::v1::SubmitRequest {
                        task: Some(rpc::v1::submit_request::Task::TaskJson(task_json.clone())),
                        options: Some(orchestrator::options::to_rpc(&options)),
                        idempotency_key: key,
                    };
                    let reply = client.submit(request).await.map_err(rpc::RpcError::from)?;
                    submitted.push((task.name.clone(), method, seed, reply.into_inner().job_id));
                }
            }
        }
        println!("submitted {} jobs to {url}", submitted.len());
        let mut results = Vec::new();
        for (name, method, seed, job_id) in submitted {
            let mut running_since = None;
            let job = loop {
                let request = rpc::v1::GetJobRequest { job_id };
                let job = client.get_job(request).await.map_err(rpc::RpcError::from)?.into_inner();
                match job.state.as_str() {
                    "done" => break job,
                    "failed" | "canceled" => {
                        bail!("{name} / {} seed {seed}: job {job_id} {}: {}", method.name(), job.state, job.error)
                    }
                    "running" if running_since.is_none() => running_since = Some(Instant::now()),
                    _ => {}
                }
                tokio::time::sleep(std::time::Duration::from_millis(200)).await;
            };
            let summary: Summary = serde_json::from_str(&job.result_json)
                .with_context(|| format!("job {job_id}'s result"))?;
            let request = rpc::v1::GetJobRequest { job_id };
            let generations = client.list_generations(request).await.map_err(rpc::RpcError::from)?;
            let ran = generations.into_inner().generations.len();
            let seconds = running_since.map_or(0.0, |t| t.elapsed().as_secs_f64());
            let t = trial(&summary, ran, seconds);
            println!(
                "  {name:<16} {:<13} seed {seed}: initial {:.3}, best {:.3} (job {job_id}, {} rollouts)",
                method.name(),
                t.initial,
                t.best,
                t.rollouts
            );
            results.push(t);
        }
        Ok(results)
    })
}

/// FNV-1a over the parts: a key's digest of what decides a trial.
fn fnv(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for &b in *part {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
        h = (h ^ 0xff).wrapping_mul(0x0100_0000_01b3);
    }
    h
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
