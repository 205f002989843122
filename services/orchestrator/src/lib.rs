//! The optimisation orchestrator. A submitted task is a job (the store's `jobs` row) and a
//! queue item of kind `job`; an orchestrator claims the item, holds its lease with
//! heartbeats, and runs the job's stages:
//!
//! - **design**: the designer service proposes the tool and its plan; the proposal is kept
//!   in `designs`, once, so a resumed job never asks again (a model designer costs money).
//! - **build**: the geometry service builds the tool (a design that does not build fails
//!   the job with the rule it breaks).
//! - **plan**: the starting plan is written out with the design.
//! - **optimise**: CMA-ES through [`pipeline::Optimiser`]. Each generation's candidates are
//!   enqueued as rollout jobs with idempotency keys (`job{J}:g{G}:c{I}`), scored by the
//!   sim workers, told to CMA-ES, and the checkpoint is written in the same transaction as
//!   the generation's candidates and scores. A generation is recorded once; asked again
//!   from the same checkpoint CMA-ES proposes the same points, whose keys find the same
//!   rollout jobs, so a candidate is neither lost nor counted twice across restarts.
//! - **report**: the start and the best are scored on the task as written (the search may
//!   use a coarser MPM grid), the best tool is built and rendered, and the artifacts and the
//!   result are stored.
//!
//! Every stage is idempotent, so a job resumes by running from the top: an orchestrator
//! that dies loses its lease, and the next one to claim the job picks it up from its last
//! checkpoint. Store and service outages are waited out; a job fails only on a broken
//! rule. The numbers equal `robotsmith run`'s with the same task, seed and budget.

pub mod options;
pub mod server;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use pipeline::{
    Answer, Built, Candidate, DesignRecord, Designer, Grid, Job, Record, Renders, RolloutJob,
    RolloutResult, Scored, Step,
};
use rpc::v1::designer_client::DesignerClient;
use rpc::v1::geometry_client::GeometryClient;
use rpc::v1::render_client::RenderClient;
use rpc::{Authed, ErrorCode, RpcError, ServiceToken};
use serde_json::json;
use store::{
    ArtifactStore, CandidateRow, GenerationRow, ItemState, JobStatus, Lease, LocalArtifacts,
    NewItem, Patience, Queue, QueueError, Records, Store, retry,
};
use tasks::TaskSpec;
use tonic::transport::Channel;

pub use options::JobOptions;

/// The queue kind of a job's own item.
pub use store::JOB_KIND as KIND;

/// The services an orchestrator calls.
#[derive(Debug, Clone)]
pub struct Clients {
    pub designer: DesignerClient<Authed>,
    pub geometry: GeometryClient<Authed>,
    /// None: no renders (the job's result says so).
    pub render: Option<RenderClient<Authed>>,
}

impl Clients {
    /// Clients for services at these URLs (`http://host:port`), connected lazily and
    /// reconnected whenever a call finds the connection gone; each call carries `token`.
    pub fn connect_lazy(
        designer: &str,
        geometry: &str,
        render: Option<&str>,
        token: ServiceToken,
    ) -> Result<Clients, RpcError> {
        let channel = |url: &str| {
            Channel::from_shared(url.to_string())
                .map(|e| e.connect_timeout(Duration::from_secs(5)).connect_lazy())
                .map_err(|e| RpcError::invalid("url", format!("'{url}' is not a URL: {e}")))
        };
        Ok(Clients {
            designer: DesignerClient::with_interceptor(channel(designer)?, token.clone()),
            geometry: GeometryClient::with_interceptor(channel(geometry)?, token.clone()),
            render: render
                .map(channel)
                .transpose()?
                .map(|c| RenderClient::with_interceptor(c, token.clone())),
        })
    }
}

/// How an orchestrator runs.
#[derive(Debug, Clone)]
pub struct OrchestratorOptions {
    pub name: String,
    /// The lease on a job, renewed every third of it.
    pub lease: Duration,
    /// How long to wait when no job is queued, and between looks at a generation's rollouts.
    pub idle: Duration,
    pub poll: Duration,
    /// Attempts a rollout job gets before it is dead (its candidate then scores 0).
    pub rollout_attempts: u32,
    /// Where artifacts' bytes go (files under a folder by default).
    pub artifacts: Arc<dyn ArtifactStore>,
    pub metrics: rpc::Metrics,
    /// For fault tests: stop before the first step of this kind (a [`Step::kind`]) and
    /// wait there, to be killed.
    pub pause_at: Option<String>,
}

impl OrchestratorOptions {
    /// Artifacts as files under `artifacts` (`DIR/job-J/NAME`).
    pub fn new(name: impl Into<String>, artifacts: impl Into<PathBuf>) -> OrchestratorOptions {
        OrchestratorOptions {
            name: name.into(),
            lease: Duration::from_secs(30),
            idle: Duration::from_millis(200),
            poll: Duration::from_millis(50),
            rollout_attempts: 5,
            artifacts: Arc::new(LocalArtifacts::new(artifacts)),
            metrics: rpc::Metrics::default(),
            pause_at: None,
        }
    }
}

/// Why a job stopped short.
#[derive(Debug, thiserror::Error)]
enum JobError {
    /// It breaks a rule: the job fails with this.
    #[error("{0}")]
    Fatal(String),
    /// A store or a service is away: try again.
    #[error("{0}")]
    Transient(String),
    /// The job was canceled: stop working on it.
    #[error("the job was canceled")]
    Canceled,
}

impl From<store::StoreError> for JobError {
    fn from(e: store::StoreError) -> JobError {
        match e {
            store::StoreError::Invalid(m) => JobError::Fatal(m),
            store::StoreError::Canceled(_) => JobError::Canceled,
            other => JobError::Transient(other.to_string()),
        }
    }
}

impl From<RpcError> for JobError {
    fn from(e: RpcError) -> JobError {
        match e.code {
            ErrorCode::Unavailable => JobError::Transient(e.message),
            _ => JobError::Fatal(e.message),
        }
    }
}

impl From<tonic::Status> for JobError {
    fn from(s: tonic::Status) -> JobError {
        RpcError::from(s).into()
    }
}

impl From<pipeline::JobError> for JobError {
    fn from(e: pipeline::JobError) -> JobError {
        JobError::Fatal(e.to_string())
    }
}

fn fatal(what: &str) -> impl Fn(serde_json::Error) -> JobError + '_ {
    move |e| JobError::Fatal(format!("{what}: {e}"))
}

fn to_json<T: serde::Serialize>(v: &T) -> Result<String, JobError> {
    serde_json::to_string(v).map_err(|e| JobError::Fatal(format!("serialising: {e}")))
}

/// The orchestrator over one store.
#[derive(Debug, Clone)]
pub struct Orchestrator {
    pub store: Store,
    pub clients: Clients,
    pub options: OrchestratorOptions,
}

/// How one claimed job ended for this orchestrator.
enum Ended {
    Finished,
    Failed(String),
    /// Another orchestrator holds it now.
    Lost,
    /// Told to stop: the job goes back to the queue.
    Stopping,
    /// Canceled on request.
    Canceled,
}

impl Orchestrator {
    /// Claim and run jobs until `stop` says so; a job in hand is given back on stop and
    /// resumes from its checkpoint wherever it is claimed next.
    pub async fn run(&self, mut stop: tokio::sync::watch::Receiver<bool>) {
        let name = &self.options.name;
        while !*stop.borrow() {
            let claimed = async {
                let reaped = self.store.reap().await?;
                self.options.metrics.lease_expiries.inc_by(reaped);
                self.store.claim(KIND, name, self.options.lease).await
            };
            let lease = match claimed.await {
                Ok(Some(lease)) => lease,
                Ok(None) => {
                    tokio::select! {
                        _ = tokio::time::sleep(self.options.idle) => {}
                        _ = stop.changed() => {}
                    }
                    continue;
                }
                Err(e) => {
                    tracing::warn!(orchestrator = %name, error = %e, "the store is not answering; waiting");
                    tokio::select! {
                        _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                        _ = stop.changed() => {}
                    }
                    continue;
                }
            };
            let Some(job_id) = lease.payload["job_id"].as_i64() else {
                let (why, policy) = ("a job item without job_id", store::RetryPolicy::default());
                let failed = retry(Patience::default(), || self.store.fail(&lease, why, &policy));
                if let Err(e) = failed.await {
                    tracing::error!(item = lease.id, error = %e, "could not fail the item; its lease will expire");
                }
                continue;
            };
            tracing::info!(orchestrator = %name, job = job_id, attempt = lease.attempt, "running job");
            let ended = loop {
                tokio::select! {
                    r = self.run_job(job_id) => match r {
                        Ok(()) => break Ended::Finished,
                        Err(JobError::Fatal(m)) => break Ended::Failed(m),
                        Err(JobError::Canceled) => break Ended::Canceled,
                        Err(JobError::Transient(m)) => {
                            tracing::warn!(job = job_id, error = %m, "waiting to go on");
                            tokio::time::sleep(Duration::from_secs(1)).await;
                        }
                    },
                    _ = self.hold(&lease) => break Ended::Lost,
                    _ = stop.changed() => break Ended::Stopping,
                }
            };
            match ended {
                Ended::Finished => {
                    self.options.metrics.jobs_finished.inc();
                    self.finish_item(&lease).await;
                    tracing::info!(job = job_id, "job finished");
                }
                Ended::Failed(why) => {
                    tracing::warn!(job = job_id, error = %why, "job failed");
                    let failed = retry(Patience::default(), || {
                        self.store.set_job(job_id, JobStatus::Failed, "finished", None, Some(&why))
                    });
                    match failed.await {
                        Ok(_) => self.finish_item(&lease).await,
                        // The item stays leased until it expires, and the job is run again.
                        Err(e) => {
                            tracing::error!(job = job_id, error = %e, "could not record the failure")
                        }
                    }
                }
                Ended::Canceled => {
                    // Said once the item is finished: who reads "stopped" finds it so.
                    self.finish_item(&lease).await;
                    tracing::info!(job = job_id, "job canceled; stopped");
                }
                Ended::Lost => tracing::warn!(job = job_id, "lost the job's lease; leaving it"),
                Ended::Stopping => {
                    match retry(Patience::default(), || self.store.release(&lease)).await {
                        Ok(()) => {
                            tracing::info!(job = job_id, "stopping; the job is back on the queue")
                        }
                        Err(e) => {
                            tracing::warn!(job = job_id, error = %e, "stopping; the job returns when its lease expires")
                        }
                    }
                }
            }
        }
    }

    /// The job's item done; one that cannot be marked so (the store stayed away, or the
    /// lease was lost) is said in the log, and its lease expires and the finished job is
    /// found ended by whoever claims it next.
    async fn finish_item(&self, lease: &Lease) {
        let result = json!({});
        if let Err(e) = retry(Patience::default(), || self.store.complete(lease, &result)).await {
            tracing::warn!(item = lease.id, error = %e, "could not complete the job's item");
        }
    }

    /// Returns when the lease is lost; renews it until then.
    async fn hold(&self, lease: &Lease) {
        loop {
            tokio::time::sleep(self.options.lease / 3).await;
            if let Err(QueueError::Stale { .. }) =
                self.store.heartbeat(lease, self.options.lease).await
            {
                return;
            }
        }
    }

    /// Keep an artifact (whole) and record it.
    async fn artifact(
        &self,
        job_id: i64,
        name: &str,
        media_type: &str,
        bytes: &[u8],
    ) -> Result<(), JobError> {
        let location = self
            .options
            .artifacts
            .put(job_id, name, bytes)
            .map_err(|e| JobError::Transient(e.to_string()))?;
        self.store.put_artifact(job_id, name, media_type, &location, bytes.len() as u64).await?;
        Ok(())
    }

    async fn unless_canceled(&self, job_id: i64) -> Result<(), JobError> {
        match self.store.job_record(job_id).await? {
            Some(r) if r.state == JobStatus::Canceled => Err(JobError::Canceled),
            _ => Ok(()),
        }
    }

    /// Run (or resume) a job to its end: [`pipeline::Job`] says what it needs, this
    /// answers from the store, the services and the worker pool.
    async fn run_job(&self, job_id: i64) -> Result<(), JobError> {
        let record = self
            .store
            .job_record(job_id)
            .await?
            .ok_or_else(|| JobError::Fatal(format!("job {job_id} does not exist")))?;
        match record.state {
            JobStatus::Canceled => return Err(JobError::Canceled),
            JobStatus::Done | JobStatus::Failed => return Ok(()),
            JobStatus::Queued | JobStatus::Running => {}
        }
        let options: JobOptions =
            serde_json::from_value(record.options.clone()).map_err(fatal("jobs.options"))?;
        let spec = self.store.job_task(job_id).await?;
        let spec = spec.ok_or_else(|| JobError::Fatal(format!("job {job_id} has no task")))?;
        let task: TaskSpec = serde_json::from_value(spec).map_err(fatal("tasks.spec"))?;
        let mut job = Job::new(task, options)?;
        let (mut answer, mut began) = (Answer::Next, Instant::now());
        loop {
            let step = job.next(answer)?;
            if self.options.pause_at.as_deref() == Some(step.kind()) {
                tracing::warn!(job = job_id, step = step.kind(), "paused before the step, as told");
                std::future::pending::<()>().await;
            }
            answer = match step {
                Step::Stage(stage) => {
                    self.store
                        .set_job(job_id, JobStatus::Running, stage.name(), None, None)
                        .await?;
                    Answer::Next
                }
                Step::Design { method } => Answer::Design(self.design(job_id, &job, method).await?),
                Step::Build(tool) => Answer::Built(self.build(&tool).await?),
                Step::Keep(a) => {
                    self.artifact(job_id, a.name, a.media_type, &a.bytes).await?;
                    Answer::Next
                }
                Step::Restore => {
                    Answer::Checkpoint(match self.store.last_generation(job_id).await? {
                        Some(g) => Some(
                            serde_json::from_value(g.checkpoint)
                                .map_err(fatal("generations.checkpoint"))?,
                        ),
                        None => None,
                    })
                }
                Step::Score { grid, candidates } => {
                    self.unless_canceled(job_id).await?;
                    began = Instant::now();
                    let seed = job.options().seed;
                    let scored = self.score(job_id, job.task_on(grid), candidates, seed).await?;
                    // A cancel withdraws the queued rollouts, which then read as failed:
                    // such scores are not told.
                    self.unless_canceled(job_id).await?;
                    Answer::Scores(scored)
                }
                Step::Record(r) => {
                    self.record(job_id, &r).await?;
                    self.options.metrics.generation_seconds.observe(began.elapsed().as_secs_f64());
                    Answer::Next
                }
                Step::Render { tool, best } => {
                    Answer::Rendered(self.render(job_id, &job, &tool, &best).await?)
                }
                Step::Done(summary) => {
                    let summary = serde_json::to_value(&summary).map_err(fatal("summary"))?;
                    self.store
                        .set_job(job_id, JobStatus::Done, "finished", Some(&summary), None)
                        .await?;
                    return Ok(());
                }
            };
        }
    }

    /// The job's design: the one kept, or the designer service's, kept once.
    async fn design(
        &self,
        job_id: i64,
        job: &Job,
        method: pipeline::Method,
    ) -> Result<Box<DesignRecord>, JobError> {
        if let Some(kept) = self.store.design(job_id).await? {
            return Ok(Box::new(serde_json::from_value(kept).map_err(fatal("designs.design"))?));
        }
        let request = rpc::v1::DesignRequest {
            task_json: to_json(job.task_on(Grid::Task))?,
            method: method.name().into(),
        };
        let reply = self.clients.designer.clone().design(request).await?.into_inner();
        let proposal = match reply.design_json.as_str() {
            "" => None,
            text => Some(serde_json::from_str(text).map_err(fatal("design_json"))?),
        };
        let candidate =
            serde_json::from_str(&reply.candidate_json).map_err(fatal("candidate_json"))?;
        let record =
            DesignRecord { proposal, candidate, note: reply.note, designer: Designer::Offline };
        let kept = self
            .store
            .put_design(job_id, &serde_json::to_value(&record).map_err(fatal("design"))?)
            .await?;
        Ok(Box::new(serde_json::from_value(kept).map_err(fatal("designs.design"))?))
    }

    /// A generation, its candidates and its checkpoint, in one transaction.
    async fn record(&self, job_id: i64, r: &Record) -> Result<(), JobError> {
        let rows: Vec<CandidateRow> = r
            .candidates
            .iter()
            .map(|c| CandidateRow {
                index: c.index,
                parameters: json!(c.x),
                score: Some(c.score),
                status: if c.failed { "failed".into() } else { "scored".into() },
                reason: c.reason.clone(),
                worker: c.worker.clone(),
                seconds: c.seconds,
            })
            .collect();
        let row = GenerationRow {
            index: r.generation.index as u32,
            checkpoint: serde_json::to_value(&r.checkpoint).map_err(fatal("checkpoint"))?,
            best: r.generation.best,
            mean: r.mean,
            worst: r.worst,
        };
        self.store.record_generation(job_id, &row, &rows).await?;
        let g = &r.generation;
        tracing::info!(
            job = job_id,
            generation = g.index + 1,
            best = g.best,
            best_so_far = g.best_so_far,
            "generation recorded"
        );
        Ok(())
    }

    /// The tool built by the geometry service; a design that breaks a rule is the job's
    /// answer (`Err`), a service that is away is waited for.
    async fn build(&self, tool: &tool::ToolDesign) -> Result<Result<Built, String>, JobError> {
        let request = rpc::v1::BuildRequest { design_json: to_json(tool)? };
        match self.clients.geometry.clone().build(request).await {
            Ok(reply) => {
                let r = reply.into_inner();
                let report = serde_json::from_str(&r.report_json).map_err(|e| {
                    JobError::Fatal(format!("the geometry service's build report: {e}"))
                })?;
                Ok(Ok(Built { stl: r.stl, obj: r.obj, glb: r.glb, report }))
            }
            Err(status) => match RpcError::from(status) {
                e if e.code == ErrorCode::InvalidArgument => Ok(Err(e.message)),
                e => Err(e.into()),
            },
        }
    }

    /// The best tool's five views as artifacts, and its rollout on the task as written
    /// filmed as a GIF beside them; a render service that cannot render (no GPU, no
    /// lavapipe) is said in the result instead of failing the job, a film that fails is
    /// logged and the views stand.
    async fn render(
        &self,
        job_id: i64,
        job: &Job,
        tool: &tool::ToolDesign,
        best: &Candidate,
    ) -> Result<Renders, JobError> {
        let Some(client) = &self.clients.render else {
            return Ok(Renders::Not("not rendered: no render service".into()));
        };
        let film = rpc::v1::RenderRolloutRequest {
            task_json: to_json(job.task_on(Grid::Task))?,
            candidate_json: to_json(best)?,
            seed: job.options().seed,
        };
        match client.clone().render_rollout(film).await {
            Ok(reply) => {
                let reply = reply.into_inner();
                self.artifact(job_id, "rollout.gif", "image/gif", &reply.gif).await?;
            }
            Err(status) => {
                tracing::warn!(job = job_id, error = %RpcError::from(status), "no rollout film");
            }
        }
        let request =
            rpc::v1::RenderToolRequest { design_json: to_json(tool)?, size: 512, views: vec![] };
        match client.clone().render_tool(request).await {
            Ok(reply) => {
                let mut names = Vec::new();
                for image in reply.into_inner().images {
                    let name = format!("renders/{}.png", image.view);
                    self.artifact(job_id, &name, "image/png", &image.png).await?;
                    names.push(name);
                }
                Ok(Renders::Views(names))
            }
            Err(status) => {
                let e = RpcError::from(status);
                tracing::warn!(job = job_id, error = %e, "no renders");
                Ok(Renders::Not(format!("not rendered: {e}")))
            }
        }
    }

    /// Score candidates on the worker pool: each becomes a rollout job keyed by the job
    /// and `key` (so asking again finds the same job), and this waits for them all. A
    /// candidate that did not decode scores 0 without a rollout; a rollout job that died
    /// (its attempts spent) scores 0 with its last error.
    async fn score(
        &self,
        job_id: i64,
        task: &TaskSpec,
        candidates: Vec<(String, Result<Candidate, String>)>,
        seed: u64,
    ) -> Result<Vec<Scored>, JobError> {
        let mut jobs = Vec::new();
        let mut slots = Vec::new();
        for (key, candidate) in &candidates {
            if let Ok(c) = candidate {
                let rollout = RolloutJob { task: task.clone(), candidate: c.clone(), seed };
                let payload = serde_json::to_value(&rollout).map_err(fatal("rollout job"))?;
                let attempts = self.options.rollout_attempts;
                let mut job = NewItem {
                    max_attempts: attempts,
                    ..NewItem::new(store::ROLLOUT_KIND, payload)
                };
                job.idempotency_key = Some(format!("job{job_id}:{key}"));
                jobs.push(job);
                slots.push(Some(jobs.len() - 1));
            } else {
                slots.push(None);
            }
        }
        let ids = if jobs.is_empty() { Vec::new() } else { self.store.enqueue(&jobs).await? };
        let mut results: Vec<Option<Scored>> = vec![None; ids.len()];
        loop {
            for (k, id) in ids.iter().enumerate() {
                if results[k].is_some() {
                    continue;
                }
                let Some(row) = self.store.job(*id).await? else {
                    return Err(JobError::Fatal(format!("rollout job {id} vanished")));
                };
                results[k] = match row.state {
                    ItemState::Done => {
                        let r: RolloutResult =
                            serde_json::from_value(row.result.unwrap_or_default())
                                .map_err(fatal("rollout result"))?;
                        Some(Scored {
                            evaluation: r.evaluation,
                            worker: row.worker,
                            seconds: Some(r.seconds),
                            failed: false,
                        })
                    }
                    ItemState::Dead => {
                        let why = row.last_error.unwrap_or_else(|| "the rollout job died".into());
                        Some(Scored::failed(format!("the rollout never finished: {why}")))
                    }
                    ItemState::Queued | ItemState::Leased => None,
                };
            }
            if results.iter().all(Option::is_some) {
                break;
            }
            tokio::time::sleep(self.options.poll).await;
        }
        let mut results = results.into_iter().map(|r| r.unwrap_or_else(missing));
        Ok(candidates
            .into_iter()
            .zip(slots)
            .map(|((_, c), slot)| match (slot, c) {
                (Some(_), _) => results.next().unwrap_or_else(missing),
                (None, Err(reason)) => Scored::failed(reason),
                (None, Ok(_)) => missing(),
            })
            .collect())
    }
}

fn missing() -> Scored {
    Scored::failed("no result".into())
}
