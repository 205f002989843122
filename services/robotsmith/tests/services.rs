//! The services end to end, as separate processes on 127.0.0.1: a designer, a geometry and
//! a render server, an orchestrator and two sim workers, all `robotsmith serve` with one
//! role each, against the test machine's Postgres. A reduced-budget job runs to the end
//! with the summary of `robotsmith run` with the same options; its second
//! submission under the same idempotency key makes no second job; every process stops
//! cleanly on SIGTERM.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod support;

use std::time::Duration;

use store::{ItemState, Records};
use support::{Schema, metric, rt, serve};

#[test]
fn separate_service_processes_and_two_workers_give_robotsmith_runs_scores() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let schema = Schema::new("e2e");
    let designer = serve(d, "designer", &["--services", "designer"]);
    let geometry = serve(d, "geometry", &["--services", "geometry"]);
    let render = serve(d, "render", &["--services", "render"]);
    let orchestrator = serve(
        d,
        "orchestrator",
        &[
            "--services",
            "orchestrator",
            "--database-url",
            &schema.url,
            "--designer-url",
            &designer.grpc,
            "--geometry-url",
            &geometry.grpc,
            "--render-url",
            &render.grpc,
            "--lease-seconds",
            "5",
        ],
    );
    let workers: Vec<_> = (1..=2)
        .map(|i| {
            let label = format!("worker-{i}");
            serve(d, &label, &["--services", "sim-worker", "--database-url", &schema.url])
        })
        .collect();
    let budget = ["--generations", "1", "--population", "2", "--seed", "3"];
    let keyed = [&budget[..], &["--key", "e2e-1"]].concat();
    let job = support::submit(&orchestrator.grpc, "reach", &keyed);
    assert_eq!(support::submit(&orchestrator.grpc, "reach", &keyed), job, "same key, same job");

    // A bad submission is refused by name and code, and stores nothing.
    let bad = support::robotsmith()
        .args(["submit", "reach", "--orchestrator", &orchestrator.grpc, "--population", "1"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(said.contains("options.population: must be within [2, 512], got 1"), "{said}");
    assert!(said.contains("(invalid_argument)"), "{said}");
    let unknown = support::robotsmith()
        .args(["submit", "no_such_task", "--orchestrator", &orchestrator.grpc])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&unknown.stderr);
    assert!(said.contains("builtin:") && said.contains("no_such_task"), "{said}");

    let store = schema.store();
    let row = support::wait_done(&store, job, Duration::from_secs(1500));
    assert_eq!(
        rt().block_on(store.jobs(store::JobQuery::newest(10))).unwrap().len(),
        1,
        "one job in all"
    );

    // The same job by `robotsmith run`, renders and all: the same summary, to the bit.
    let out = d.join("run");
    let run = support::robotsmith()
        .args(["run", "reach", "--generations", "1", "--population", "2", "--seed", "3"])
        .args(["--out", &out.display().to_string()])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let result = row.result.unwrap();
    assert_eq!(result, summary);
    for key in ["best_score", "initial_score", "search_best_score", "search_initial_score"] {
        assert!(result[key]["p"].as_f64().unwrap() > 0.0, "{key}");
    }

    // One generation of two candidates, each scored once, by the two workers between them.
    let generations = rt().block_on(store.generations(job)).unwrap();
    assert_eq!(generations.len(), 1);
    let candidates = rt().block_on(store.candidates(job, 0)).unwrap();
    assert_eq!(candidates.len(), 2);
    assert!(candidates.iter().all(|c| c.status == "scored" && c.seconds.unwrap() > 0.0));
    let rows = support::queue_rows(&store);
    let rollouts: Vec<_> = rows.iter().filter(|r| r.kind == "rollout").collect();
    assert_eq!(rollouts.len(), 3, "the start and two candidates");
    assert!(rollouts.iter().all(|r| r.state == ItemState::Done && r.attempts == 1));
    let mut by: Vec<&str> = rollouts.iter().filter_map(|r| r.worker.as_deref()).collect();
    by.sort();
    by.dedup();
    assert_eq!(by, ["worker-1-w0", "worker-2-w0"], "both workers ran rollouts");

    // The report's artifacts: the tool, the design and plan, and five renders.
    let artifacts = rt().block_on(store.artifacts(job)).unwrap();
    let names: Vec<&str> = artifacts.iter().map(|a| a.0.as_str()).collect();
    for want in [
        "tool.stl",
        "tool.obj",
        "tool.glb",
        "tool.urdf",
        "best_design.json",
        "best_plan.json",
        "renders/iso.png",
        "rollout.gif",
    ] {
        assert!(names.contains(&want), "{want} in {names:?}");
    }
    // The files both drivers keep are the same bytes.
    for same in ["design.json", "plan.json", "best_plan.json", "parameters.json", "scores.csv"] {
        let kept = artifacts.iter().find(|a| a.0 == same).unwrap();
        let written = std::fs::read(out.join(same)).unwrap();
        assert_eq!(std::fs::read(&kept.2).unwrap(), written, "{same}");
    }
    assert_eq!(
        names.iter().filter(|n| n.starts_with("renders/")).count(),
        5,
        "{:?}",
        result["renders"]
    );
    let iso = artifacts.iter().find(|a| a.0 == "renders/iso.png").unwrap();
    assert!(std::fs::read(&iso.2).unwrap().starts_with(b"\x89PNG"));

    // Metrics: the job, its generation and its rollouts are counted where they happened.
    let scraped = orchestrator.scrape();
    assert_eq!(metric(&scraped, "robotsmith_jobs_finished_total"), Some(1.0), "{scraped}");
    assert_eq!(metric(&scraped, "robotsmith_generation_seconds_count"), Some(1.0));
    assert_eq!(
        metric(&scraped, "robotsmith_queue_depth{kind=\"rollout\",state=\"done\"}"),
        Some(3.0)
    );
    let rollouts: f64 =
        workers.iter().map(|w| metric(&w.scrape(), "robotsmith_rollouts_total").unwrap()).sum();
    assert_eq!(rollouts, 3.0);

    for served in workers.into_iter().chain([orchestrator, designer, geometry, render]) {
        assert!(served.terminate(Duration::from_secs(30)).success());
    }
}

#[test]
fn embedded_serve_on_sqlite_gives_its_work_back_on_sigterm_and_the_job_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let reference = std::thread::spawn(|| support::reference("reach", 1, 2, 11));
    // Every role in one process, on the default store: sqlite:robotsmith.db here. The
    // first gives its rollouts back at once on SIGTERM (no drain time) and must still exit
    // promptly, the abandoned rollout running on; the second keeps the default.
    let args = ["--workers", "2", "--lease-seconds", "5"];
    let first = serve(d, "embedded-1", &[&args[..], &["--drain-seconds", "0"]].concat());
    let budget = ["--generations", "1", "--population", "2", "--seed", "11", "--no-render"];
    let job = support::submit(&first.grpc, "reach", &budget);
    let store = rt()
        .block_on(store::Store::connect(&format!("sqlite:{}", d.join("robotsmith.db").display())))
        .unwrap();
    support::wait_for("a rollout to be running", Duration::from_secs(300), || {
        support::queue_rows(&store)
            .iter()
            .any(|r| r.kind == "rollout" && r.state == ItemState::Leased)
    });
    let stopped = first.terminate(Duration::from_secs(20));
    assert!(stopped.success());
    let logs = std::fs::read_to_string(d.join("embedded-1.log")).unwrap();
    assert!(logs.contains("released on shutdown"), "{logs}");
    assert!(logs.contains("stopping; the job is back on the queue"), "{logs}");
    // Nothing is left leased: the job is back on the queue with its attempt given back, and
    // each rollout finished in the drain time or was given back too.
    let rows = support::queue_rows(&store);
    assert!(rows.iter().all(|r| r.state != ItemState::Leased), "{rows:?}");
    let item = rows.iter().find(|r| r.kind == "job").unwrap();
    assert_eq!((item.state, item.attempts), (ItemState::Queued, 0));
    let given_back = rows.iter().filter(|r| r.kind == "rollout" && r.attempts == 0).count();
    assert!(given_back >= 1, "{rows:?}");

    let second = serve(d, "embedded-2", &args);
    let row = support::wait_done(&store, job, Duration::from_secs(900));
    let (initial, best) = reference.join().unwrap();
    let result = row.result.unwrap();
    assert_eq!(result["initial_score"]["p"].as_f64(), Some(initial));
    assert_eq!(result["best_score"]["p"].as_f64(), Some(best));
    let rollouts: Vec<_> =
        support::queue_rows(&store).into_iter().filter(|r| r.kind == "rollout").collect();
    assert_eq!(rollouts.len(), 3);
    assert!(rollouts.iter().all(|r| r.state == ItemState::Done && r.attempts == 1), "{rollouts:?}");
    assert!(second.terminate(Duration::from_secs(30)).success());
}

/// A job canceled over REST while its first rollout runs: the orchestrator stops it
/// without recording a generation, its queued rollouts are withdrawn, and nothing moves it
/// afterwards.
#[test]
fn a_job_canceled_over_rest_stops_and_its_queued_work_is_withdrawn() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let served = serve(d, "cancel", &["--workers", "1", "--no-auth"]);
    let base = served.http.clone().unwrap();
    let client = reqwest::blocking::Client::new();
    let body = serde_json::json!({"task": "reach", "options": {"generations": 3, "population": 2, "render": false}});
    let made: serde_json::Value =
        client.post(format!("{base}/v1/tasks")).json(&body).send().unwrap().json().unwrap();
    let job = made["job_id"].as_i64().unwrap();
    let store = rt()
        .block_on(store::Store::connect(&format!("sqlite:{}", d.join("robotsmith.db").display())))
        .unwrap();
    support::wait_for("the start's rollout to be running", Duration::from_secs(300), || {
        support::queue_rows(&store)
            .iter()
            .any(|r| r.kind == "rollout" && r.state == ItemState::Leased)
    });
    let r = client.post(format!("{base}/v1/jobs/{job}/cancel")).send().unwrap();
    assert_eq!(r.status(), 202);
    let view: serde_json::Value = r.json().unwrap();
    assert_eq!(view["state"], "canceled");
    // The orchestrator sees it once the start is scored, and gives the job item up.
    support::wait_for("the orchestrator to stop the job", Duration::from_secs(300), || {
        served.logs().contains("job canceled; stopped")
    });
    let rows = support::queue_rows(&store);
    let start = rows.iter().find(|r| r.kind == "job").unwrap();
    assert_eq!(start.state, ItemState::Done, "the job's item is finished, not retried");
    assert!(rows.iter().filter(|r| r.kind == "rollout").all(|r| r.state != ItemState::Queued));
    let record = rt().block_on(store.job_record(job)).unwrap().unwrap();
    assert_eq!(
        (record.state.as_str(), record.error.as_deref()),
        ("canceled", Some("canceled on request"))
    );
    assert!(rt().block_on(store.generations(job)).unwrap().is_empty(), "no generation recorded");
    let again = client.post(format!("{base}/v1/jobs/{job}/cancel")).send().unwrap();
    assert_eq!(again.status(), 409);
    assert!(served.terminate(Duration::from_secs(30)).success());
}

/// `bench tasks` with `--orchestrator`: every trial a job on an orchestrator with two sim
/// workers on Postgres, and the same table (and trials, but for their wall seconds) as the
/// bench run in process with the same seeds.
#[test]
fn the_bench_on_a_fleet_of_two_workers_gives_the_in_process_table() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let schema = Schema::new("bench");
    let services = serve(d, "services", &["--services", "designer,geometry"]);
    let role = ["--services", "orchestrator", "--database-url", &schema.url];
    let urls = ["--designer-url", &services.grpc, "--geometry-url", &services.grpc];
    let orchestrator = serve(d, "orchestrator", &[&role[..], &urls].concat());
    let workers: Vec<_> = (1..=2)
        .map(|i| {
            let args = ["--services", "sim-worker", "--database-url", &schema.url];
            serve(d, &format!("worker-{i}"), &args)
        })
        .collect();
    let bench = |out: &std::path::Path, extra: &[&str]| {
        let o = support::robotsmith()
            .args(["bench", "tasks", "--tasks", "reach", "--methods", "ours,no_optimiser"])
            .args(["--trials", "2", "--population", "2", "--generations", "1"])
            .args(["--out", &out.display().to_string()])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    let here = d.join("here");
    let fleet = d.join("fleet");
    bench(&here, &[]);
    let said = bench(&fleet, &["--orchestrator", &orchestrator.grpc]);
    assert!(said.contains("submitted 4 jobs"), "{said}");
    let read = |dir: &std::path::Path, name: &str| std::fs::read_to_string(dir.join(name)).unwrap();
    assert_eq!(read(&fleet, "table.csv"), read(&here, "table.csv"));
    // trials.csv but for its last column, the wall seconds.
    let trials = |dir: &std::path::Path| -> Vec<String> {
        read(dir, "trials.csv").lines().map(|l| l.rsplit_once(',').unwrap().0.to_string()).collect()
    };
    assert_eq!(trials(&fleet), trials(&here));
    assert_eq!(trials(&here).len(), 1 + 2 * 2);
    // Both workers ran rollouts: 2 seeds x (the start and 2 candidates) for ours, the start
    // for each no_optimiser trial.
    let store = schema.store();
    let rows = support::queue_rows(&store);
    let rollouts: Vec<_> = rows.iter().filter(|r| r.kind == "rollout").collect();
    assert_eq!(rollouts.len(), 2 * 3 + 2);
    let mut by: Vec<&str> = rollouts.iter().filter_map(|r| r.worker.as_deref()).collect();
    by.sort();
    by.dedup();
    assert_eq!(by.len(), 2, "both workers ran rollouts: {by:?}");
    // Run again, the bench finds its finished jobs under their keys and submits nothing new.
    bench(&d.join("again"), &["--orchestrator", &orchestrator.grpc]);
    assert_eq!(read(&d.join("again"), "table.csv"), read(&here, "table.csv"));
    let jobs = rt().block_on(store.jobs(store::JobQuery::newest(100))).unwrap();
    assert_eq!(jobs.len(), 4);
    drop(workers);
}
