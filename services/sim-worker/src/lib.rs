//! The simulation worker: a loop that claims `rollout` jobs from the store's queue, runs
//! each rollout on a blocking thread (physics never runs on the async runtime) while a
//! heartbeat keeps its lease alive, and completes the job with the evaluation, fenced by
//! the lease's token: a worker whose lease ran out (it was paused, or the network went)
//! has its late result refused and the job is run again elsewhere. Between claims it also
//! puts expired leases back, so a fleet needs no separate reaper. N workers on N machines
//! can run against one Postgres.

use std::sync::Arc;
use std::time::Duration;

use pipeline::{Candidate, Evaluation, Evaluator, Simulator};
use serde::{Deserialize, Serialize};
use store::{NewJob, Queue, RetryPolicy, Store};
use tasks::TaskSpec;

/// The queue kind of a rollout job.
pub const KIND: &str = "rollout";

/// What a rollout job carries: everything the rollout is a pure function of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutJob {
    pub task: TaskSpec,
    pub candidate: Candidate,
    pub seed: u64,
}

impl RolloutJob {
    pub fn to_job(&self, max_attempts: u32) -> Result<NewJob, serde_json::Error> {
        Ok(NewJob { max_attempts, ..NewJob::new(KIND, serde_json::to_value(self)?) })
    }
}

/// How a worker runs.
#[derive(Debug, Clone)]
pub struct WorkerOptions {
    pub name: String,
    /// The lease taken on each job, renewed every third of it while the rollout runs.
    pub lease: Duration,
    /// How long to wait before looking again when the queue is empty.
    pub idle: Duration,
    pub retry: RetryPolicy,
    pub simulator: Simulator,
}

impl WorkerOptions {
    pub fn new(name: impl Into<String>) -> WorkerOptions {
        WorkerOptions {
            name: name.into(),
            lease: Duration::from_secs(30),
            idle: Duration::from_millis(200),
            retry: RetryPolicy::default(),
            simulator: Simulator::default(),
        }
    }
}

/// What a worker did before it stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WorkerReport {
    pub completed: u64,
    /// Results refused because the lease had been lost.
    pub stale: u64,
    /// Jobs given back as failed (a payload that does not parse).
    pub failed: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    #[error(transparent)]
    Store(#[from] store::StoreError),
}

/// Claim and run rollout jobs until `stop` says so (checked between jobs).
pub async fn run(
    store: Store,
    options: WorkerOptions,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<WorkerReport, WorkerError> {
    let simulator = Arc::new(options.simulator.clone());
    let mut report = WorkerReport::default();
    while !*stop.borrow() {
        store.reap().await?;
        let Some(lease) = store.claim(KIND, &options.name, options.lease).await? else {
            tokio::select! {
                _ = tokio::time::sleep(options.idle) => {}
                _ = stop.changed() => {}
            }
            continue;
        };
        let job: RolloutJob = match serde_json::from_value(lease.payload.clone()) {
            Ok(j) => j,
            Err(e) => {
                let why = format!("the rollout job does not parse: {e}");
                // A job that cannot parse will never run: spend its attempts at once.
                let _ = store.fail(&lease, &why, &options.retry).await;
                report.failed += 1;
                continue;
            }
        };
        let sim = simulator.clone();
        let mut rollout = tokio::task::spawn_blocking(move || -> Evaluation {
            sim.evaluate(&job.task, &job.candidate, job.seed)
        });
        let beat = options.lease / 3;
        let evaluation = loop {
            tokio::select! {
                done = &mut rollout => break done,
                _ = tokio::time::sleep(beat) => {
                    // A lost lease is not fatal here: the result will be refused, which is
                    // what keeps a job from being counted twice.
                    let _ = store.heartbeat(&lease, options.lease).await;
                }
            }
        };
        let evaluation = match evaluation {
            Ok(e) => e,
            Err(panic) => {
                // The rollout's own contract is never to panic; if it did, the job fails
                // with the reason and is retried elsewhere.
                let _ = store
                    .fail(&lease, &format!("the rollout panicked: {panic}"), &options.retry)
                    .await;
                report.failed += 1;
                continue;
            }
        };
        let result = serde_json::to_value(&evaluation).unwrap_or_default();
        match store.complete(&lease, &result).await {
            Ok(()) => report.completed += 1,
            Err(store::QueueError::Stale { .. }) => report.stale += 1,
            Err(store::QueueError::Store(e)) => return Err(e.into()),
        }
    }
    Ok(report)
}
