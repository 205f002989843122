//! What a job leaves in the store: the submitted task (with its idempotency key) and its
//! job, each CMA-ES generation with its checkpoint and its candidates' scores written in
//! one transaction, and the artifacts' records.

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::queue::NewItem;
use crate::{Store, StoreError, StoreResult, on_pool};

/// What [`Records::submit`] made, or found under the same idempotency key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Submitted {
    pub task_id: i64,
    pub job_id: i64,
    /// The queue item that starts the job (kind `job`).
    pub queue_id: i64,
    /// False when the key had been used: nothing new was made.
    pub created: bool,
}

/// Where a job stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    Queued,
    Running,
    Done,
    Failed,
    Canceled,
}

impl JobStatus {
    pub const ALL: [JobStatus; 5] = [
        JobStatus::Queued,
        JobStatus::Running,
        JobStatus::Done,
        JobStatus::Failed,
        JobStatus::Canceled,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Done => "done",
            JobStatus::Failed => "failed",
            JobStatus::Canceled => "canceled",
        }
    }

    /// Done, failed or canceled: it moves no more.
    pub fn ended(self) -> bool {
        matches!(self, JobStatus::Done | JobStatus::Failed | JobStatus::Canceled)
    }

    fn parse(s: &str) -> StoreResult<JobStatus> {
        JobStatus::ALL
            .into_iter()
            .find(|j| j.as_str() == s)
            .ok_or_else(|| StoreError::Invalid(format!("jobs.state '{s}' is not a state")))
    }
}

impl std::fmt::Display for JobStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// So that tests and logs can say `row.state == "done"`.
impl PartialEq<&str> for JobStatus {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

/// A job as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskRow {
    pub job_id: i64,
    pub task_id: i64,
    pub task_name: String,
    pub state: JobStatus,
    pub stage: String,
    pub options: Value,
    pub result: Option<Value>,
    pub error: Option<String>,
    /// The API token that submitted it (none over gRPC or with auth off).
    pub owner: Option<i64>,
    pub created_ms: i64,
    pub updated_ms: i64,
}

/// Which jobs [`Records::jobs`] lists: newest first, `limit` at most, ids below `before`
/// (the page after one ending there), and only `owner`'s when given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JobQuery {
    pub owner: Option<i64>,
    pub before: Option<i64>,
    pub limit: u32,
}

impl JobQuery {
    pub fn newest(limit: u32) -> JobQuery {
        JobQuery { owner: None, before: None, limit }
    }
}

/// What [`Records::cancel_job`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Cancel {
    /// The job was queued or running and is canceled now; its queued work is withdrawn.
    Canceled,
    /// It had already ended, in this state.
    Ended(JobStatus),
}

/// One CMA-ES generation as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationRow {
    pub index: u32,
    /// The serialised CMA-ES state after this generation's tell.
    pub checkpoint: Value,
    pub best: f64,
    pub mean: f64,
    pub worst: f64,
}

/// A generation's scores alone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GenerationScores {
    pub index: u32,
    pub best: f64,
    pub mean: f64,
    pub worst: f64,
}

/// One candidate of a generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateRow {
    pub index: u32,
    pub parameters: Value,
    pub score: Option<f64>,
    /// `scored` or `failed`.
    pub status: String,
    pub reason: Option<String>,
    pub worker: Option<String>,
    pub seconds: Option<f64>,
}

/// The records' operations.
#[allow(async_fn_in_trait)]
pub trait Records {
    /// A task and its job, and the queue item that starts it, in one transaction; with an
    /// idempotency key used before, the earlier ones.
    async fn submit(
        &self,
        name: &str,
        spec: &Value,
        options: &Value,
        key: Option<&str>,
        owner: Option<i64>,
    ) -> StoreResult<Submitted>;
    async fn job_record(&self, job_id: i64) -> StoreResult<Option<TaskRow>>;
    /// A job's version (raised by every change of its state, stage, result or generations)
    /// and its owner, in one indexed lookup.
    async fn job_version(&self, job_id: i64) -> StoreResult<Option<(i64, Option<i64>)>>;
    /// The task document a job was submitted with.
    async fn job_task(&self, job_id: i64) -> StoreResult<Option<Value>>;
    /// Record the job's design (the designer's proposal and starting candidate); a job has
    /// one, so a second call keeps the first and returns it.
    async fn put_design(&self, job_id: i64, design: &Value) -> StoreResult<Value>;
    async fn design(&self, job_id: i64) -> StoreResult<Option<Value>>;
    /// Jobs, newest first, as `query` picks them.
    async fn jobs(&self, query: JobQuery) -> StoreResult<Vec<TaskRow>>;
    /// Cancel a queued or running job, and withdraw its queued items (its start and its
    /// rollouts) from the queue, in one transaction; `None` when there is no such job. The
    /// orchestrator running it sees the state and stops; [`Records::set_job`] never moves
    /// a canceled job again.
    async fn cancel_job(&self, job_id: i64) -> StoreResult<Option<Cancel>>;
    /// Move a job to `state` and `stage`; [`StoreError::Canceled`] (and nothing changed)
    /// when it was canceled.
    async fn set_job(
        &self,
        job_id: i64,
        state: JobStatus,
        stage: &str,
        result: Option<&Value>,
        error: Option<&str>,
    ) -> StoreResult<()>;
    /// A generation's checkpoint and its candidates in one transaction. `false` (and
    /// nothing written) when the generation is already recorded: a resumed orchestrator
    /// never counts a generation twice.
    async fn record_generation(
        &self,
        job_id: i64,
        generation: &GenerationRow,
        candidates: &[CandidateRow],
    ) -> StoreResult<bool>;
    async fn generations(&self, job_id: i64) -> StoreResult<Vec<GenerationRow>>;
    async fn last_generation(&self, job_id: i64) -> StoreResult<Option<GenerationRow>>;
    /// Each generation's scores, without its checkpoint (cheap to poll).
    async fn generation_scores(&self, job_id: i64) -> StoreResult<Vec<GenerationScores>>;
    async fn candidates(&self, job_id: i64, generation: u32) -> StoreResult<Vec<CandidateRow>>;
    /// Record an artifact kept at `location` (replacing one of the same name).
    async fn put_artifact(
        &self,
        job_id: i64,
        name: &str,
        media_type: &str,
        location: &str,
        bytes: u64,
    ) -> StoreResult<()>;
    /// `(name, media_type, location, bytes)` of a job's artifacts, by name.
    async fn artifacts(&self, job_id: i64) -> StoreResult<Vec<(String, String, String, u64)>>;
}

const JOB_SELECT: &str = "SELECT j.id, t.id, t.name, j.state, j.stage, j.options, j.result, \
     j.error, j.owner_token, j.created_ms, j.updated_ms FROM jobs j JOIN tasks t ON t.id = j.task_id";
type JobRowTuple = (
    i64,
    i64,
    String,
    String,
    String,
    String,
    Option<String>,
    Option<String>,
    Option<i64>,
    i64,
    i64,
);

fn to_task_row(r: JobRowTuple) -> StoreResult<TaskRow> {
    Ok(TaskRow {
        job_id: r.0,
        task_id: r.1,
        task_name: r.2,
        state: JobStatus::parse(&r.3)?,
        stage: r.4,
        options: json(&r.5, "jobs.options")?,
        result: r.6.as_deref().map(|s| json(s, "jobs.result")).transpose()?,
        error: r.7,
        owner: r.8,
        created_ms: r.9,
        updated_ms: r.10,
    })
}

const GENERATION_SELECT: &str =
    "SELECT CAST(idx AS BIGINT), checkpoint, best, mean, worst FROM generations";
type GenerationTuple = (i64, String, f64, f64, f64);

fn to_generation(r: GenerationTuple) -> StoreResult<GenerationRow> {
    Ok(GenerationRow {
        index: r.0 as u32,
        checkpoint: json(&r.1, "generations.checkpoint")?,
        best: r.2,
        mean: r.3,
        worst: r.4,
    })
}

fn json(s: &str, what: &str) -> StoreResult<Value> {
    serde_json::from_str(s).map_err(|e| StoreError::Invalid(format!("{what}: {e}")))
}

impl Records for Store {
    async fn submit(
        &self,
        name: &str,
        spec: &Value,
        options: &Value,
        key: Option<&str>,
        owner: Option<i64>,
    ) -> StoreResult<Submitted> {
        let now = self.now_sql();
        let insert_task = format!(
            "INSERT INTO tasks (name, spec, idempotency_key, created_ms) VALUES ($1, $2, $3, {now}) \
             ON CONFLICT (idempotency_key) DO NOTHING RETURNING id"
        );
        let insert_job = format!(
            "INSERT INTO jobs (task_id, options, state, stage, owner_token, created_ms, updated_ms) \
             VALUES ($1, $2, 'queued', 'design', $3, {now}, {now}) RETURNING id"
        );
        let existing = "SELECT t.id, j.id, q.id FROM tasks t JOIN jobs j ON j.task_id = t.id \
             JOIN queue q ON q.idempotency_key = 'job:' || CAST(j.id AS TEXT) \
             WHERE t.idempotency_key = $1 ORDER BY j.id LIMIT 1";
        let enqueue = format!(
            "INSERT INTO queue (kind, payload, state, attempts, max_attempts, run_after_ms, \
             idempotency_key, created_ms, updated_ms) \
             VALUES ('job', $1, 'queued', 0, 10, {now}, $2, {now}, {now}) RETURNING id"
        );
        on_pool!(self, pool => {
            let mut tx = pool.begin().await?;
            let task: Option<i64> = sqlx::query_scalar(&insert_task)
                .bind(name)
                .bind(spec.to_string())
                .bind(key)
                .fetch_optional(&mut *tx)
                .await?;
            let Some(task_id) = task else {
                // The key was used: hand back what it made.
                let (task_id, job_id, queue_id): (i64, i64, i64) =
                    sqlx::query_as(existing).bind(key).fetch_one(&mut *tx).await?;
                tx.commit().await?;
                return Ok(Submitted { task_id, job_id, queue_id, created: false });
            };
            let job_id: i64 =
                sqlx::query_scalar(&insert_job).bind(task_id).bind(options.to_string()).bind(owner).fetch_one(&mut *tx).await?;
            let start = NewItem::new(crate::JOB_KIND, serde_json::json!({ "job_id": job_id }));
            let queue_id: i64 = sqlx::query_scalar(&enqueue)
                .bind(start.payload.to_string())
                .bind(format!("job:{job_id}"))
                .fetch_one(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(Submitted { task_id, job_id, queue_id, created: true })
        })
    }

    async fn job_record(&self, job_id: i64) -> StoreResult<Option<TaskRow>> {
        let sql = format!("{JOB_SELECT} WHERE j.id = $1");
        let row: Option<JobRowTuple> =
            on_pool!(self, pool => sqlx::query_as(&sql).bind(job_id).fetch_optional(pool).await?);
        row.map(to_task_row).transpose()
    }

    async fn job_version(&self, job_id: i64) -> StoreResult<Option<(i64, Option<i64>)>> {
        let sql = "SELECT version, owner_token FROM jobs WHERE id = $1";
        Ok(on_pool!(self, pool => sqlx::query_as(sql).bind(job_id).fetch_optional(pool).await?))
    }

    async fn jobs(&self, query: JobQuery) -> StoreResult<Vec<TaskRow>> {
        let sql = format!(
            "{JOB_SELECT} WHERE ($1 IS NULL OR j.owner_token = $1) AND ($2 IS NULL OR j.id < $2) \
             ORDER BY j.id DESC LIMIT $3"
        );
        let rows: Vec<JobRowTuple> = on_pool!(self, pool => {
            sqlx::query_as(&sql)
                .bind(query.owner)
                .bind(query.before)
                .bind(query.limit as i64)
                .fetch_all(pool)
                .await?
        });
        rows.into_iter().map(to_task_row).collect()
    }

    async fn cancel_job(&self, job_id: i64) -> StoreResult<Option<Cancel>> {
        let now = self.now_sql();
        let cancel = format!(
            "UPDATE jobs SET state = 'canceled', error = 'canceled on request', version = version + 1, \
             updated_ms = {now} WHERE id = $1 AND state IN ('queued', 'running')"
        );
        // The job's start (`job:J`) and its rollouts (`jobJ:...`) that no one holds.
        let withdraw = format!(
            "UPDATE queue SET state = 'dead', last_error = 'the job was canceled', updated_ms = {now} \
             WHERE state = 'queued' AND (idempotency_key = $1 OR idempotency_key LIKE $2)"
        );
        let state = "SELECT state FROM jobs WHERE id = $1";
        on_pool!(self, pool => {
            let mut tx = pool.begin().await?;
            let n = sqlx::query(&cancel).bind(job_id).execute(&mut *tx).await?.rows_affected();
            if n == 0 {
                let s: Option<String> = sqlx::query_scalar(state).bind(job_id).fetch_optional(&mut *tx).await?;
                tx.rollback().await?;
                return s.map(|s| JobStatus::parse(&s).map(Cancel::Ended)).transpose();
            }
            sqlx::query(&withdraw)
                .bind(format!("job:{job_id}"))
                .bind(format!("job{job_id}:%"))
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
            Ok(Some(Cancel::Canceled))
        })
    }

    async fn job_task(&self, job_id: i64) -> StoreResult<Option<Value>> {
        let sql = "SELECT t.spec FROM jobs j JOIN tasks t ON t.id = j.task_id WHERE j.id = $1";
        let spec: Option<String> = on_pool!(self, pool => sqlx::query_scalar(sql).bind(job_id).fetch_optional(pool).await?);
        spec.map(|s| json(&s, "tasks.spec")).transpose()
    }

    async fn put_design(&self, job_id: i64, design: &Value) -> StoreResult<Value> {
        // One design a job: insert only when there is none, in one statement.
        let sql = format!(
            "INSERT INTO designs (job_id, design, created_ms) SELECT $1, $2, {} \
             WHERE NOT EXISTS (SELECT 1 FROM designs WHERE job_id = $1)",
            self.now_sql()
        );
        on_pool!(self, pool => {
            sqlx::query(&sql).bind(job_id).bind(design.to_string()).execute(pool).await?;
        });
        self.design(job_id)
            .await?
            .ok_or_else(|| StoreError::Invalid(format!("job {job_id}: the design was not kept")))
    }

    async fn design(&self, job_id: i64) -> StoreResult<Option<Value>> {
        let sql = "SELECT design FROM designs WHERE job_id = $1 ORDER BY id LIMIT 1";
        let d: Option<String> = on_pool!(self, pool => sqlx::query_scalar(sql).bind(job_id).fetch_optional(pool).await?);
        d.map(|s| json(&s, "designs.design")).transpose()
    }

    async fn set_job(
        &self,
        job_id: i64,
        state: JobStatus,
        stage: &str,
        result: Option<&Value>,
        error: Option<&str>,
    ) -> StoreResult<()> {
        let sql = format!(
            "UPDATE jobs SET state = $2, stage = $3, result = COALESCE($4, result), error = $5, \
             version = version + 1, updated_ms = {} WHERE id = $1 AND state <> 'canceled'",
            self.now_sql()
        );
        let n = on_pool!(self, pool => {
            sqlx::query(&sql)
                .bind(job_id)
                .bind(state.as_str())
                .bind(stage)
                .bind(result.map(Value::to_string))
                .bind(error)
                .execute(pool)
                .await?
                .rows_affected()
        });
        if n == 1 {
            return Ok(());
        }
        match self.job_record(job_id).await? {
            Some(_) => Err(StoreError::Canceled(job_id)),
            None => Err(StoreError::Invalid(format!("job {job_id} does not exist"))),
        }
    }

    async fn record_generation(
        &self,
        job_id: i64,
        g: &GenerationRow,
        candidates: &[CandidateRow],
    ) -> StoreResult<bool> {
        let insert_generation = format!(
            "INSERT INTO generations (job_id, idx, checkpoint, best, mean, worst, created_ms) \
             VALUES ($1, $2, $3, $4, $5, $6, {}) ON CONFLICT (job_id, idx) DO NOTHING",
            self.now_sql()
        );
        let touch = format!(
            "UPDATE jobs SET version = version + 1, updated_ms = {} WHERE id = $1",
            self.now_sql()
        );
        let insert_candidate = "INSERT INTO candidates (job_id, generation, idx, parameters, score, status, \
             reason, worker, seconds) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)";
        for c in candidates {
            if !matches!(c.status.as_str(), "scored" | "failed") {
                return Err(StoreError::Invalid(format!(
                    "candidates[{}].status: must be scored or failed, got '{}'",
                    c.index, c.status
                )));
            }
        }
        on_pool!(self, pool => {
            let mut tx = pool.begin().await?;
            let n = sqlx::query(&insert_generation)
                .bind(job_id)
                .bind(g.index as i64)
                .bind(g.checkpoint.to_string())
                .bind(g.best)
                .bind(g.mean)
                .bind(g.worst)
                .execute(&mut *tx)
                .await?
                .rows_affected();
            if n == 0 {
                tx.rollback().await?;
                return Ok(false);
            }
            for c in candidates {
                sqlx::query(insert_candidate)
                    .bind(job_id)
                    .bind(g.index as i64)
                    .bind(c.index as i64)
                    .bind(c.parameters.to_string())
                    .bind(c.score)
                    .bind(&c.status)
                    .bind(&c.reason)
                    .bind(&c.worker)
                    .bind(c.seconds)
                    .execute(&mut *tx)
                    .await?;
            }
            sqlx::query(&touch).bind(job_id).execute(&mut *tx).await?;
            tx.commit().await?;
            Ok(true)
        })
    }

    async fn generations(&self, job_id: i64) -> StoreResult<Vec<GenerationRow>> {
        let sql = format!("{GENERATION_SELECT} WHERE job_id = $1 ORDER BY idx");
        let rows: Vec<GenerationTuple> =
            on_pool!(self, pool => sqlx::query_as(&sql).bind(job_id).fetch_all(pool).await?);
        rows.into_iter().map(to_generation).collect()
    }

    async fn last_generation(&self, job_id: i64) -> StoreResult<Option<GenerationRow>> {
        let sql = format!("{GENERATION_SELECT} WHERE job_id = $1 ORDER BY idx DESC LIMIT 1");
        let row: Option<GenerationTuple> =
            on_pool!(self, pool => sqlx::query_as(&sql).bind(job_id).fetch_optional(pool).await?);
        row.map(to_generation).transpose()
    }

    async fn generation_scores(&self, job_id: i64) -> StoreResult<Vec<GenerationScores>> {
        let sql = "SELECT CAST(idx AS BIGINT), best, mean, worst FROM generations \
             WHERE job_id = $1 ORDER BY idx";
        let rows: Vec<(i64, f64, f64, f64)> =
            on_pool!(self, pool => sqlx::query_as(sql).bind(job_id).fetch_all(pool).await?);
        Ok(rows
            .into_iter()
            .map(|r| GenerationScores { index: r.0 as u32, best: r.1, mean: r.2, worst: r.3 })
            .collect())
    }

    async fn candidates(&self, job_id: i64, generation: u32) -> StoreResult<Vec<CandidateRow>> {
        let sql = "SELECT CAST(idx AS BIGINT), parameters, score, status, reason, worker, seconds \
             FROM candidates WHERE job_id = $1 AND generation = $2 ORDER BY idx";
        type Row = (i64, String, Option<f64>, String, Option<String>, Option<String>, Option<f64>);
        let rows: Vec<Row> = on_pool!(self, pool => {
            sqlx::query_as(sql).bind(job_id).bind(generation as i64).fetch_all(pool).await?
        });
        rows.into_iter()
            .map(|r| {
                Ok(CandidateRow {
                    index: r.0 as u32,
                    parameters: json(&r.1, "candidates.parameters")?,
                    score: r.2,
                    status: r.3,
                    reason: r.4,
                    worker: r.5,
                    seconds: r.6,
                })
            })
            .collect()
    }

    async fn put_artifact(
        &self,
        job_id: i64,
        name: &str,
        media_type: &str,
        location: &str,
        bytes: u64,
    ) -> StoreResult<()> {
        let now = self.now_sql();
        let sql = format!(
            "INSERT INTO artifacts (job_id, name, media_type, location, bytes, created_ms) \
             VALUES ($1, $2, $3, $4, $5, {now}) ON CONFLICT (job_id, name) DO UPDATE SET \
             media_type = excluded.media_type, location = excluded.location, bytes = excluded.bytes, \
             created_ms = excluded.created_ms"
        );
        on_pool!(self, pool => {
            sqlx::query(&sql).bind(job_id).bind(name).bind(media_type).bind(location).bind(bytes as i64).execute(pool).await?;
        });
        Ok(())
    }

    async fn artifacts(&self, job_id: i64) -> StoreResult<Vec<(String, String, String, u64)>> {
        let sql = "SELECT name, media_type, location, bytes FROM artifacts WHERE job_id = $1 ORDER BY name";
        let rows: Vec<(String, String, String, i64)> =
            on_pool!(self, pool => sqlx::query_as(sql).bind(job_id).fetch_all(pool).await?);
        Ok(rows.into_iter().map(|(n, m, l, b)| (n, m, l, b as u64)).collect())
    }
}
