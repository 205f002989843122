//! The simulation worker: a loop that claims `rollout` jobs from the store's queue, runs
//! each rollout on a blocking thread (physics never runs on the async runtime) while a
//! heartbeat keeps its lease alive, and completes the job with the evaluation, fenced by
//! the lease's token: a worker whose lease ran out (it was paused, or the network went)
//! has its late result refused and the job is run again elsewhere. Between claims it also
//! puts expired leases back, so a fleet needs no separate reaper. N workers on N machines
//! can run against one Postgres. A database that goes away (a restart, a failover) is
//! waited for, not fatal. Told to stop, a worker finishes the rollout in hand if it ends
//! within [`WorkerOptions::drain`] and otherwise gives the job back untried.
//!
//! [`server`] is the `Simulator` gRPC service: one rollout on demand, and the loop's
//! counts.

pub mod server;

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use pipeline::{Evaluation, Evaluator, Simulator};
use store::{NewItem, Queue, QueueError, RetryPolicy, Store};

pub use pipeline::{RolloutJob, RolloutResult};
/// The queue kind of a rollout job.
pub use store::ROLLOUT_KIND as KIND;

/// A rollout job as a queue item with this many attempts.
pub fn rollout_item(job: &RolloutJob, max_attempts: u32) -> Result<NewItem, serde_json::Error> {
    Ok(NewItem { max_attempts, ..NewItem::new(KIND, serde_json::to_value(job)?) })
}

/// What a worker has done, shared with its gRPC service.
#[derive(Debug, Default)]
pub struct Counters {
    pub completed: AtomicU64,
    /// Results refused because the lease had been lost.
    pub stale: AtomicU64,
    /// Jobs given back as failed (a payload that does not parse, a rollout that panicked).
    pub failed: AtomicU64,
    /// Jobs given back untried on shutdown.
    pub released: AtomicU64,
}

/// How a worker runs.
#[derive(Debug, Clone)]
pub struct WorkerOptions {
    pub name: String,
    /// The lease taken on each job, renewed every third of it while the rollout runs.
    pub lease: Duration,
    /// How long to wait before looking again when the queue is empty.
    pub idle: Duration,
    /// On stop, how long to wait for the rollout in hand before giving it back.
    pub drain: Duration,
    pub retry: RetryPolicy,
    pub simulator: Simulator,
    pub counters: Arc<Counters>,
    pub metrics: rpc::Metrics,
}

impl WorkerOptions {
    pub fn new(name: impl Into<String>) -> WorkerOptions {
        WorkerOptions {
            name: name.into(),
            lease: Duration::from_secs(30),
            idle: Duration::from_millis(200),
            drain: Duration::from_secs(10),
            retry: RetryPolicy::default(),
            simulator: Simulator::default(),
            counters: Arc::default(),
            metrics: rpc::Metrics::default(),
        }
    }
}

/// What a worker did before it stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WorkerReport {
    pub completed: u64,
    pub stale: u64,
    pub failed: u64,
    pub released: u64,
}

impl WorkerReport {
    fn of(c: &Counters) -> WorkerReport {
        WorkerReport {
            completed: c.completed.load(Ordering::Relaxed),
            stale: c.stale.load(Ordering::Relaxed),
            failed: c.failed.load(Ordering::Relaxed),
            released: c.released.load(Ordering::Relaxed),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    #[error(transparent)]
    Store(#[from] store::StoreError),
}

/// How long to wait for a database that stopped answering before trying again.
const RECONNECT: Duration = Duration::from_secs(1);

/// Claim and run rollout jobs until `stop` says so.
pub async fn run(
    store: Store,
    options: WorkerOptions,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<WorkerReport, WorkerError> {
    let simulator = Arc::new(options.simulator.clone());
    let counters = options.counters.clone();
    while !*stop.borrow() {
        let claimed = async {
            let reaped = store.reap().await?;
            options.metrics.lease_expiries.inc_by(reaped);
            store.claim(KIND, &options.name, options.lease).await
        };
        let lease = match claimed.await {
            Ok(Some(lease)) => lease,
            Ok(None) => {
                tokio::select! {
                    _ = tokio::time::sleep(options.idle) => {}
                    _ = stop.changed() => {}
                }
                continue;
            }
            Err(e) => {
                tracing::warn!(worker = %options.name, error = %e, "the store is not answering; waiting");
                tokio::select! {
                    _ = tokio::time::sleep(RECONNECT) => {}
                    _ = stop.changed() => {}
                }
                continue;
            }
        };
        let job: RolloutJob = match serde_json::from_value(lease.payload.clone()) {
            Ok(j) => j,
            Err(e) => {
                let why = format!("the rollout job does not parse: {e}");
                tracing::warn!(worker = %options.name, job = lease.id, "{why}");
                give_up(&store, &lease, &why, &options).await;
                counters.failed.fetch_add(1, Ordering::Relaxed);
                continue;
            }
        };
        tracing::debug!(worker = %options.name, job = lease.id, attempt = lease.attempt, "rollout");
        let sim = simulator.clone();
        let started = Instant::now();
        let mut rollout = tokio::task::spawn_blocking(move || -> Evaluation {
            sim.evaluate(&job.task, &job.candidate, job.seed)
        });
        let beat = options.lease / 3;
        let mut stopping: Option<tokio::time::Instant> = None;
        let evaluation = loop {
            let drain_left =
                stopping.map(|t| t.saturating_duration_since(tokio::time::Instant::now()));
            tokio::select! {
                done = &mut rollout => break Some(done),
                _ = tokio::time::sleep(beat) => {
                    // A lost lease is not fatal here: the result will be refused, which is
                    // what keeps a job from being counted twice; a store away is tried
                    // again at the next beat. Either is said.
                    if let Err(e) = store.heartbeat(&lease, options.lease).await {
                        tracing::warn!(worker = %options.name, job = lease.id, error = %e, "heartbeat not renewed");
                    }
                }
                _ = stop.changed(), if stopping.is_none() => {
                    stopping = Some(tokio::time::Instant::now() + options.drain);
                }
                _ = tokio::time::sleep(drain_left.unwrap_or_default()), if drain_left.is_some() => {
                    break None;
                }
            }
        };
        let Some(evaluation) = evaluation else {
            // Stopping, and the rollout would not end in time: give the job back.
            if store.release(&lease).await.is_ok() {
                counters.released.fetch_add(1, Ordering::Relaxed);
            }
            tracing::info!(worker = %options.name, job = lease.id, "released on shutdown");
            break;
        };
        let seconds = started.elapsed().as_secs_f64();
        let evaluation = match evaluation {
            Ok(e) => e,
            Err(panic) => {
                // The rollout's own contract is never to panic; if it did, the job fails
                // with the reason and is retried elsewhere.
                give_up(&store, &lease, &format!("the rollout panicked: {panic}"), &options).await;
                counters.failed.fetch_add(1, Ordering::Relaxed);
                continue;
            }
        };
        let result =
            serde_json::to_value(RolloutResult { evaluation, seconds }).unwrap_or_default();
        // The database may be restarting: keep trying while the lease can still be valid.
        let deadline = Instant::now() + options.lease;
        loop {
            match store.complete(&lease, &result).await {
                Ok(()) => {
                    counters.completed.fetch_add(1, Ordering::Relaxed);
                    options.metrics.rollouts.inc();
                }
                Err(QueueError::Stale { .. }) => {
                    tracing::warn!(worker = %options.name, job = lease.id, "late result refused: the lease was lost");
                    counters.stale.fetch_add(1, Ordering::Relaxed);
                    options.metrics.stale_results.inc();
                }
                Err(QueueError::Store(e)) if Instant::now() < deadline => {
                    tracing::warn!(worker = %options.name, error = %e, "completing: the store is not answering; retrying");
                    tokio::time::sleep(RECONNECT).await;
                    continue;
                }
                Err(QueueError::Store(e)) => {
                    tracing::warn!(worker = %options.name, error = %e, "the result is lost; the job will run again");
                }
            }
            break;
        }
    }
    Ok(WorkerReport::of(&counters))
}

/// Fail a rollout item with the reason, retried while the store is away; one that still
/// cannot be failed is said in the log, and its lease expires and it runs again elsewhere.
async fn give_up(store: &Store, lease: &store::Lease, why: &str, options: &WorkerOptions) {
    let failed =
        store::retry(store::Patience::default(), || store.fail(lease, why, &options.retry));
    if let Err(e) = failed.await {
        tracing::error!(worker = %options.name, job = lease.id, error = %e, "could not fail the job");
    }
}
