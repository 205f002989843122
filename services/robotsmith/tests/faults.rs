//! Faults against the real Postgres, on one job of two generations: a sim worker killed
//! with SIGKILL mid-rollout (its job is run again elsewhere once the lease expires), the
//! orchestrator killed with SIGKILL after a generation and started again (the job resumes
//! from that generation's checkpoint), and a worker paused with SIGSTOP mid-rollout until
//! another has finished its job, then let go (its late result is refused). The job ends
//! with the scores of an uninterrupted search, and no candidate is lost or counted twice.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod support;

use std::time::Duration;

use store::{ItemState, QueueItem, Records};
use support::{Schema, metric, queue_rows, rt, serve, wait_for};

const LONG: Duration = Duration::from_secs(900);

fn rollouts(store: &store::Store) -> Vec<QueueItem> {
    let mut rows: Vec<QueueItem> =
        queue_rows(store).into_iter().filter(|r| r.kind == "rollout").collect();
    rows.sort_by_key(|r| r.id);
    rows
}

#[test]
fn killed_and_paused_workers_and_a_killed_orchestrator_lose_no_candidate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let schema = Schema::new("faults");
    // The uninterrupted search, in this process, beside the services.
    let reference = std::thread::spawn(|| support::reference("reach", 2, 2, 5));
    let services = serve(d, "services", &["--services", "designer,geometry"]);
    let url = schema.url.clone();
    let lease = ["--lease-seconds", "3"];
    let orchestrator_args = [
        &["--services", "orchestrator", "--database-url", &url][..],
        &["--designer-url", &services.grpc, "--geometry-url", &services.grpc],
        &lease,
    ]
    .concat();
    let worker_args = [&["--services", "sim-worker", "--database-url", &url][..], &lease].concat();
    let first = serve(d, "orchestrator-1", &orchestrator_args);
    let a = serve(d, "worker-a", &worker_args);
    let job = support::submit(
        &first.grpc,
        "reach",
        &["--generations", "2", "--population", "2", "--seed", "5", "--no-render"],
    );
    let store = schema.store();

    // 1. Worker a takes the start's rollout and is killed in the middle of it.
    wait_for("worker a to take a rollout", LONG, || {
        rollouts(&store).first().is_some_and(|r| r.worker.as_deref() == Some("worker-a-w0"))
    });
    a.signal("KILL");
    drop(a);
    let b = serve(d, "worker-b", &worker_args);

    // 2. Once generation 0 is recorded, the orchestrator is killed and another started.
    wait_for("generation 0", LONG, || !rt().block_on(store.generations(job)).unwrap().is_empty());
    first.signal("KILL");
    drop(first);
    let _second = serve(d, "orchestrator-2", &orchestrator_args);

    // 3. Worker b takes a generation-1 rollout and is paused; worker c runs it after the
    //    lease expires; b, let go, finishes late and is refused.
    let mut paused = 0;
    wait_for("worker b to take a generation-1 rollout", LONG, || {
        let rows = rollouts(&store);
        match rows
            .iter()
            .skip(3)
            .find(|r| r.state == ItemState::Leased && r.worker.as_deref() == Some("worker-b-w0"))
        {
            Some(r) => {
                paused = r.id;
                true
            }
            None => false,
        }
    });
    b.signal("STOP");
    let c = serve(d, "worker-c", &worker_args);
    wait_for("worker c to finish the paused worker's rollout", LONG, || {
        rollouts(&store).iter().any(|r| {
            r.id == paused
                && r.state == ItemState::Done
                && r.worker.as_deref() == Some("worker-c-w0")
        })
    });
    b.signal("CONT");
    wait_for("worker b's late result to be refused", LONG, || {
        b.logs().contains("late result refused")
    });

    let row = support::wait_done(&store, job, LONG);
    let (initial, best) = reference.join().unwrap();
    let result = row.result.unwrap();
    assert_eq!(result["search_initial_score"]["p"].as_f64(), Some(initial));
    assert_eq!(result["best_score"]["p"].as_f64(), Some(best));

    // Each generation once, each candidate once and scored.
    let generations = rt().block_on(store.generations(job)).unwrap();
    assert_eq!(generations.iter().map(|g| g.index).collect::<Vec<_>>(), [0, 1]);
    for g in 0..2 {
        let candidates = rt().block_on(store.candidates(job, g)).unwrap();
        assert_eq!(candidates.iter().map(|c| c.index).collect::<Vec<_>>(), [0, 1]);
        assert!(candidates.iter().all(|c| c.status == "scored"), "{candidates:?}");
    }
    // Five rollouts in all, whoever ran them: the killed one and the paused one twice.
    let rows = rollouts(&store);
    assert_eq!(rows.len(), 5, "the start and 2 x 2 candidates, none enqueued twice");
    assert!(rows.iter().all(|r| r.state == ItemState::Done), "{rows:?}");
    assert_eq!((rows[0].attempts, rows[0].worker.as_deref()), (2, Some("worker-b-w0")));
    let again = rows.iter().find(|r| r.id == paused).unwrap();
    assert_eq!((again.attempts, again.worker.as_deref()), (2, Some("worker-c-w0")));
    // The job's own item was claimed twice: by the killed orchestrator, then by the new one.
    let item = queue_rows(&store).into_iter().find(|r| r.kind == "job").unwrap();
    assert_eq!((item.state, item.attempts), (ItemState::Done, 2));
    assert_eq!(metric(&b.scrape(), "robotsmith_stale_results_total"), Some(1.0));
    drop(c);
}

/// The orchestrator killed with SIGKILL before each kind of job step in turn (a new one
/// started each time, told to stop before the next kind), then one left to finish: the job
/// ends with exactly the summary of `robotsmith run` with the same options, each
/// generation recorded once.
#[test]
fn an_orchestrator_killed_before_every_kind_of_step_ends_with_the_summary_of_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_path_buf();
    let schema = Schema::new("steps");
    let budget = ["--generations", "2", "--population", "2", "--seed", "4"];
    // The same job in process, beside the services.
    let out = d.join("run");
    let run = {
        let out = out.display().to_string();
        std::thread::spawn(move || {
            support::robotsmith().args(["run", "reach"]).args(budget).args(["--out", &out]).output()
        })
    };
    let services = serve(&d, "services", &["--services", "designer,geometry,render"]);
    let lease = ["--lease-seconds", "2"];
    let url = schema.url.clone();
    let orchestrator = |kind: Option<&str>| {
        let mut args = vec!["--services", "orchestrator", "--database-url", &url];
        args.extend(["--designer-url", &services.grpc, "--geometry-url", &services.grpc]);
        args.extend(["--render-url", &services.grpc]);
        args.extend(lease);
        if let Some(k) = kind {
            args.extend(["--pause-at", k]);
        }
        serve(&d, &format!("orchestrator-{}", kind.unwrap_or("last")), &args)
    };
    let worker_args = [&["--services", "sim-worker", "--database-url", &url][..], &lease].concat();
    let _worker = serve(&d, "worker", &worker_args);

    let mut held = orchestrator(Some(pipeline::Step::KINDS[0]));
    let job = support::submit(&held.grpc, "reach", &budget);
    for next in pipeline::Step::KINDS[1..].iter().copied().map(Some).chain([None]) {
        wait_for("the orchestrator to pause", LONG, || {
            held.logs().contains("paused before the step, as told")
        });
        held.signal("KILL");
        held = orchestrator(next);
    }
    let store = schema.store();
    let row = support::wait_done(&store, job, LONG);
    let result = row.result.unwrap();
    let run = run.join().unwrap().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(result, summary);
    let generations = rt().block_on(store.generations(job)).unwrap();
    assert_eq!(generations.iter().map(|g| g.index).collect::<Vec<_>>(), [0, 1]);
    // Each candidate rolled out once: the start and 2 x 2, whoever asked for them.
    assert_eq!(rollouts(&store).len(), 5);
    // Every orchestrator but the last claimed the job and was killed holding it.
    let item = queue_rows(&store).into_iter().find(|r| r.kind == "job").unwrap();
    assert_eq!(
        (item.state, item.attempts),
        (ItemState::Done, 1 + pipeline::Step::KINDS.len() as u32)
    );
}
