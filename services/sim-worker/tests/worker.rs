//! Sim workers against the store's queue, on a SQLite file and on the real Postgres: two
//! workers score every rollout job exactly once, with the numbers the in-process simulator
//! gives; a job whose worker lost its lease is run again by a live worker, and the lost
//! worker's late result is refused.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::time::Duration;

use pipeline::{Evaluation, Evaluator, Method, Simulator};
use serde_json::json;
use sim_worker::{KIND, RolloutJob, WorkerOptions};
use store::{ItemState, Queue, Store};

const POSTGRES: &str = "postgres://postgres@127.0.0.1:5432/test";

fn postgres_url() -> String {
    std::env::var("ROBOTSMITH_TEST_POSTGRES").unwrap_or_else(|_| POSTGRES.into())
}

/// Run `body` on a fresh SQLite store and on a fresh Postgres schema (dropped after).
fn on_both<F, Fut>(body: F)
where
    F: Fn(Store) -> Fut,
    Fut: Future<Output = ()>,
{
    let rt =
        tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    rt.block_on(async {
        let dir = tempfile::tempdir().unwrap();
        let sqlite =
            Store::connect(&format!("sqlite:{}", dir.path().join("q.db").display())).await.unwrap();
        body(sqlite.clone()).await;
        sqlite.close().await;
        let schema = format!("w_{}", std::process::id());
        let pg = Store::connect_with(&postgres_url(), Some(&schema))
            .await
            .unwrap_or_else(|e| panic!("Postgres is required for the worker's tests: {e}"));
        body(pg.clone()).await;
        pg.close().await;
        Store::drop_schema(&postgres_url(), &schema).await.unwrap();
    });
}

fn jobs() -> Vec<RolloutJob> {
    let task = tasks::TaskSpec::builtin("reach").unwrap();
    let ours =
        pipeline::start(&task, Method::Ours, &tool::BuildOptions::default()).unwrap().candidate;
    let no_tool =
        pipeline::start(&task, Method::NoTool, &tool::BuildOptions::default()).unwrap().candidate;
    vec![
        RolloutJob { task: task.clone(), candidate: ours, seed: 0 },
        RolloutJob { task, candidate: no_tool, seed: 1 },
    ]
}

fn options(name: &str) -> WorkerOptions {
    WorkerOptions {
        idle: Duration::from_millis(50),
        lease: Duration::from_secs(20),
        ..WorkerOptions::new(name)
    }
}

async fn wait_done(store: &Store, n: u64) {
    for _ in 0..1200 {
        if store.depth(Some(KIND)).await.unwrap().done >= n {
            return;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("the jobs were not done in 120 s: {:?}", store.depth(Some(KIND)).await.unwrap());
}

#[test]
fn two_workers_score_every_rollout_once_as_the_in_process_simulator_does() {
    let jobs = jobs();
    let expected: Vec<Evaluation> =
        jobs.iter().map(|j| Simulator::default().evaluate(&j.task, &j.candidate, j.seed)).collect();
    assert!(
        expected[0].score.p > 0.9 && expected[1].score.p < 0.5,
        "the rake reaches, the hand alone does not"
    );
    on_both(|store| {
        let jobs = jobs.clone();
        let expected = expected.clone();
        async move {
            let new: Vec<_> =
                jobs.iter().map(|j| sim_worker::rollout_item(j, 3).unwrap()).collect();
            let ids = store.enqueue(&new).await.unwrap();
            let (stop, stopped) = tokio::sync::watch::channel(false);
            let workers: Vec<_> = ["w1", "w2"]
                .iter()
                .map(|n| tokio::spawn(sim_worker::run(store.clone(), options(n), stopped.clone())))
                .collect();
            wait_done(&store, 2).await;
            stop.send(true).unwrap();
            let mut completed = 0;
            for w in workers {
                let r = w.await.unwrap().unwrap();
                assert_eq!(r.stale, 0);
                completed += r.completed;
            }
            assert_eq!(completed, 2, "{}: each job once", store.backend_name());
            for (id, want) in ids.iter().zip(&expected) {
                let row = store.job(*id).await.unwrap().unwrap();
                assert_eq!((row.state, row.attempts), (ItemState::Done, 1));
                let got: Evaluation =
                    serde_json::from_value::<sim_worker::RolloutResult>(row.result.unwrap())
                        .unwrap()
                        .evaluation;
                assert_eq!(got.score, want.score, "{}: bit for bit", store.backend_name());
            }
        }
    });
}

#[test]
fn a_job_whose_worker_lost_its_lease_is_run_again_and_the_late_result_refused() {
    let job = jobs().remove(1);
    on_both(|store| {
        let job = job.clone();
        async move {
            let id = store.enqueue(&[sim_worker::rollout_item(&job, 3).unwrap()]).await.unwrap()[0];
            // A worker takes it and is never heard of again (killed, or cut off).
            let lost =
                store.claim(KIND, "lost", Duration::from_millis(300)).await.unwrap().unwrap();
            let (stop, stopped) = tokio::sync::watch::channel(false);
            let live = tokio::spawn(sim_worker::run(store.clone(), options("live"), stopped));
            wait_done(&store, 1).await;
            stop.send(true).unwrap();
            assert_eq!(live.await.unwrap().unwrap().completed, 1);
            let row = store.job(id).await.unwrap().unwrap();
            assert_eq!((row.attempts, row.worker.as_deref()), (2, Some("live")));
            let late = store.complete(&lost, &json!({"score": {"p": 1.0}})).await;
            assert!(late.is_err(), "{}: the lost worker's result is refused", store.backend_name());
            let row = store.job(id).await.unwrap().unwrap();
            let got: Evaluation =
                serde_json::from_value::<sim_worker::RolloutResult>(row.result.unwrap())
                    .unwrap()
                    .evaluation;
            assert!(got.score.p < 0.5, "the live worker's score stands");
        }
    });
}
