//! The job queue in the store's `queue` table: transactional enqueue with idempotency keys,
//! claims that skip locked rows, leases with fencing tokens and heartbeats, retries with
//! backoff and jitter, re-queueing of expired leases and a dead state.

use std::time::Duration;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use sqlx::Row;

use crate::{Backend, Store, StoreError, StoreResult, on_pool};

/// A job to put on the queue.
#[derive(Debug, Clone, PartialEq)]
pub struct NewItem {
    pub kind: String,
    pub payload: Value,
    /// Attempts before the job goes to the dead state.
    pub max_attempts: u32,
    /// A second enqueue with the same key returns the first job instead of a new one.
    pub idempotency_key: Option<String>,
}

impl NewItem {
    pub fn new(kind: impl Into<String>, payload: Value) -> NewItem {
        NewItem { kind: kind.into(), payload, max_attempts: 5, idempotency_key: None }
    }
}

/// A claimed job: its lease is valid until `expires_ms` unless renewed, and only for
/// `token`.
#[derive(Debug, Clone, PartialEq)]
pub struct Lease {
    pub id: i64,
    /// The fencing token of this attempt; a write with an older one is refused.
    pub token: i64,
    pub kind: String,
    pub payload: Value,
    /// This attempt's number, from 1.
    pub attempt: u32,
    pub max_attempts: u32,
    pub expires_ms: i64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ItemState {
    Queued,
    Leased,
    Done,
    Dead,
}

impl ItemState {
    fn parse(s: &str) -> StoreResult<ItemState> {
        match s {
            "queued" => Ok(ItemState::Queued),
            "leased" => Ok(ItemState::Leased),
            "done" => Ok(ItemState::Done),
            "dead" => Ok(ItemState::Dead),
            other => Err(StoreError::Invalid(format!("queue.state '{other}' is not a state"))),
        }
    }
}

/// A queue row as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct QueueItem {
    pub id: i64,
    pub kind: String,
    pub payload: Value,
    pub state: ItemState,
    pub attempts: u32,
    pub max_attempts: u32,
    pub token: i64,
    pub worker: Option<String>,
    pub result: Option<Value>,
    pub last_error: Option<String>,
    pub run_after_ms: i64,
}

/// How many jobs are in each state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct QueueDepth {
    pub queued: u64,
    pub leased: u64,
    pub done: u64,
    pub dead: u64,
}

/// When a failed job is tried again: `base * 2^(attempt - 1)`, at most `max`, times a
/// jitter factor uniform in [0.5, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryPolicy {
    pub base: Duration,
    pub max: Duration,
}

impl Default for RetryPolicy {
    fn default() -> Self {
        RetryPolicy { base: Duration::from_secs(1), max: Duration::from_secs(60) }
    }
}

impl RetryPolicy {
    pub fn delay(&self, attempt: u32) -> Duration {
        let full =
            self.base.saturating_mul(1u32 << attempt.saturating_sub(1).min(20)).min(self.max);
        full.mul_f64(0.5 + 0.5 * jitter())
    }
}

/// Uniform in [0, 1): retry times need spread, not reproducibility.
fn jitter() -> f64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default()
            .as_nanos(),
    );
    (h.finish() >> 11) as f64 / (1u64 << 53) as f64
}

/// What [`Queue::fail`] did with the job.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FailOutcome {
    /// Back in the queue, ready at this time (unix ms).
    Retry { at_ms: i64 },
    /// Its attempts are spent.
    Dead,
}

/// Why a queue write was refused.
#[derive(Debug, thiserror::Error)]
pub enum QueueError {
    #[error(
        "job {id}: the lease with token {token} is not the job's current one (it expired, or \
         another worker holds the job now)"
    )]
    Stale { id: i64, token: i64 },
    #[error(transparent)]
    Store(#[from] StoreError),
}

impl From<sqlx::Error> for QueueError {
    fn from(e: sqlx::Error) -> Self {
        QueueError::Store(StoreError::Db(e))
    }
}

pub type QueueResult<T> = Result<T, QueueError>;

/// The queue's operations, as the orchestrator and the workers use them.
#[allow(async_fn_in_trait)]
pub trait Queue {
    /// Put jobs on the queue in one transaction; their ids, in order (a job whose key was
    /// used before gives the earlier job's id).
    async fn enqueue(&self, jobs: &[NewItem]) -> StoreResult<Vec<i64>>;
    /// Lease the oldest ready job of `kind` for `lease`, or `None`.
    async fn claim(&self, kind: &str, worker: &str, lease: Duration) -> StoreResult<Option<Lease>>;
    /// Extend a lease by `lease` from now.
    async fn heartbeat(&self, lease: &Lease, extend: Duration) -> QueueResult<i64>;
    /// Finish a job with its result.
    async fn complete(&self, lease: &Lease, result: &Value) -> QueueResult<()>;
    /// Give a job back after a failure: retried later, or dead when its attempts are spent.
    async fn fail(
        &self,
        lease: &Lease,
        error: &str,
        policy: &RetryPolicy,
    ) -> QueueResult<FailOutcome>;
    /// Give a job back untried (a worker shutting down): queued again at once, the attempt
    /// not counted.
    async fn release(&self, lease: &Lease) -> QueueResult<()>;
    /// Put back every job whose lease expired (dead when its attempts are spent); how many.
    async fn reap(&self) -> StoreResult<u64>;
    async fn job(&self, id: i64) -> StoreResult<Option<QueueItem>>;
    async fn depth(&self, kind: Option<&str>) -> StoreResult<QueueDepth>;
}

/// A queue row's columns, in [`JOB_COLUMNS`]' order.
type JobTuple = (
    i64,
    String,
    String,
    String,
    i64,
    i64,
    i64,
    Option<String>,
    Option<String>,
    Option<String>,
    i64,
);

fn to_job(t: JobTuple) -> StoreResult<QueueItem> {
    let json = |s: &str| serde_json::from_str(s).map_err(|e| StoreError::Invalid(e.to_string()));
    Ok(QueueItem {
        id: t.0,
        kind: t.1,
        payload: json(&t.2)?,
        state: ItemState::parse(&t.3)?,
        attempts: t.4 as u32,
        max_attempts: t.5 as u32,
        token: t.6,
        worker: t.7,
        result: t.8.as_deref().map(json).transpose()?,
        last_error: t.9,
        run_after_ms: t.10,
    })
}

const JOB_COLUMNS: &str = "id, kind, payload, state, CAST(attempts AS BIGINT) AS attempts, \
    CAST(max_attempts AS BIGINT) AS max_attempts, lease_token, worker, result, last_error, run_after_ms";

impl Store {
    /// The condition that `lease` is the job's live lease.
    fn live(&self) -> String {
        format!(
            "id = $1 AND lease_token = $2 AND state = 'leased' AND lease_expires_ms > {}",
            self.now_sql()
        )
    }
}

impl Queue for Store {
    async fn enqueue(&self, jobs: &[NewItem]) -> StoreResult<Vec<i64>> {
        let now = self.now_sql();
        let insert = format!(
            "INSERT INTO queue (kind, payload, state, attempts, max_attempts, run_after_ms, \
             idempotency_key, created_ms, updated_ms) \
             VALUES ($1, $2, 'queued', 0, $3, {now}, $4, {now}, {now}) \
             ON CONFLICT (idempotency_key) DO NOTHING RETURNING id"
        );
        let by_key = "SELECT id FROM queue WHERE idempotency_key = $1";
        for j in jobs {
            if j.max_attempts == 0 {
                return Err(StoreError::Invalid(format!(
                    "job '{}': max_attempts must be at least 1",
                    j.kind
                )));
            }
        }
        on_pool!(self, pool => {
            let mut tx = pool.begin().await?;
            let mut ids = Vec::with_capacity(jobs.len());
            for j in jobs {
                let id: Option<i64> = sqlx::query_scalar(&insert)
                    .bind(&j.kind)
                    .bind(j.payload.to_string())
                    .bind(j.max_attempts as i64)
                    .bind(&j.idempotency_key)
                    .fetch_optional(&mut *tx)
                    .await?;
                let id = match id {
                    Some(id) => id,
                    None => sqlx::query_scalar(by_key).bind(&j.idempotency_key).fetch_one(&mut *tx).await?,
                };
                ids.push(id);
            }
            tx.commit().await?;
            Ok(ids)
        })
    }

    async fn claim(&self, kind: &str, worker: &str, lease: Duration) -> StoreResult<Option<Lease>> {
        let now = self.now_sql();
        let lock = match self.backend {
            Backend::Postgres(_) => "FOR UPDATE SKIP LOCKED",
            Backend::Sqlite(_) => "",
        };
        let sql = format!(
            "UPDATE queue SET state = 'leased', attempts = attempts + 1, \
             lease_token = lease_token + 1, lease_expires_ms = {now} + $3, worker = $2, \
             updated_ms = {now} \
             WHERE id = (SELECT id FROM queue WHERE state = 'queued' AND kind = $1 \
             AND run_after_ms <= {now} ORDER BY run_after_ms, id LIMIT 1 {lock}) \
             RETURNING id, lease_token, kind, payload, CAST(attempts AS BIGINT) AS attempts, \
             CAST(max_attempts AS BIGINT) AS max_attempts, lease_expires_ms"
        );
        let ms = lease.as_millis() as i64;
        on_pool!(self, pool => {
            let row = sqlx::query(&sql).bind(kind).bind(worker).bind(ms).fetch_optional(pool).await?;
            let Some(r) = row else { return Ok(None) };
            let payload: String = r.try_get("payload")?;
            Ok(Some(Lease {
                id: r.try_get("id")?,
                token: r.try_get("lease_token")?,
                kind: r.try_get("kind")?,
                payload: serde_json::from_str(&payload).map_err(|e| StoreError::Invalid(e.to_string()))?,
                attempt: r.try_get::<i64, _>("attempts")? as u32,
                max_attempts: r.try_get::<i64, _>("max_attempts")? as u32,
                expires_ms: r.try_get("lease_expires_ms")?,
            }))
        })
    }

    async fn heartbeat(&self, lease: &Lease, extend: Duration) -> QueueResult<i64> {
        let now = self.now_sql();
        let sql = format!(
            "UPDATE queue SET lease_expires_ms = {now} + $3, updated_ms = {now} WHERE {} \
             RETURNING lease_expires_ms",
            self.live()
        );
        let ms = extend.as_millis() as i64;
        let expires: Option<i64> = on_pool!(self, pool => {
            sqlx::query_scalar(&sql).bind(lease.id).bind(lease.token).bind(ms).fetch_optional(pool).await?
        });
        expires.ok_or(QueueError::Stale { id: lease.id, token: lease.token })
    }

    async fn complete(&self, lease: &Lease, result: &Value) -> QueueResult<()> {
        let now = self.now_sql();
        let sql = format!(
            "UPDATE queue SET state = 'done', result = $3, lease_expires_ms = NULL, \
             updated_ms = {now} WHERE {}",
            self.live()
        );
        let done = on_pool!(self, pool => {
            sqlx::query(&sql).bind(lease.id).bind(lease.token).bind(result.to_string()).execute(pool).await?.rows_affected()
        });
        if done == 1 { Ok(()) } else { Err(QueueError::Stale { id: lease.id, token: lease.token }) }
    }

    async fn fail(
        &self,
        lease: &Lease,
        error: &str,
        policy: &RetryPolicy,
    ) -> QueueResult<FailOutcome> {
        let now = self.now_sql();
        let dead = lease.attempt >= lease.max_attempts;
        let delay = if dead { 0 } else { policy.delay(lease.attempt).as_millis() as i64 };
        let sql = format!(
            "UPDATE queue SET state = $3, last_error = $4, run_after_ms = {now} + $5, \
             lease_expires_ms = NULL, worker = NULL, updated_ms = {now} WHERE {} \
             RETURNING run_after_ms",
            self.live()
        );
        let state = if dead { "dead" } else { "queued" };
        let at: Option<i64> = on_pool!(self, pool => {
            sqlx::query_scalar(&sql)
                .bind(lease.id)
                .bind(lease.token)
                .bind(state)
                .bind(error)
                .bind(delay)
                .fetch_optional(pool)
                .await?
        });
        match at {
            None => Err(QueueError::Stale { id: lease.id, token: lease.token }),
            Some(_) if dead => Ok(FailOutcome::Dead),
            Some(at_ms) => Ok(FailOutcome::Retry { at_ms }),
        }
    }

    async fn release(&self, lease: &Lease) -> QueueResult<()> {
        let now = self.now_sql();
        let sql = format!(
            "UPDATE queue SET state = 'queued', attempts = attempts - 1, lease_expires_ms = NULL, \
             worker = NULL, run_after_ms = {now}, updated_ms = {now} WHERE {}",
            self.live()
        );
        let n = on_pool!(self, pool => {
            sqlx::query(&sql).bind(lease.id).bind(lease.token).execute(pool).await?.rows_affected()
        });
        if n == 1 { Ok(()) } else { Err(QueueError::Stale { id: lease.id, token: lease.token }) }
    }

    async fn reap(&self) -> StoreResult<u64> {
        let now = self.now_sql();
        let sql = format!(
            "UPDATE queue SET state = CASE WHEN attempts >= max_attempts THEN 'dead' ELSE 'queued' END, \
             last_error = 'the lease of ' || COALESCE(worker, 'a worker') || ' expired', \
             lease_expires_ms = NULL, worker = NULL, run_after_ms = {now}, updated_ms = {now} \
             WHERE state = 'leased' AND lease_expires_ms <= {now}"
        );
        Ok(on_pool!(self, pool => sqlx::query(&sql).execute(pool).await?.rows_affected()))
    }

    async fn job(&self, id: i64) -> StoreResult<Option<QueueItem>> {
        let sql = format!("SELECT {JOB_COLUMNS} FROM queue WHERE id = $1");
        let row: Option<JobTuple> =
            on_pool!(self, pool => sqlx::query_as(&sql).bind(id).fetch_optional(pool).await?);
        row.map(to_job).transpose()
    }

    async fn depth(&self, kind: Option<&str>) -> StoreResult<QueueDepth> {
        let sql =
            "SELECT state, COUNT(*) AS n FROM queue WHERE ($1 IS NULL OR kind = $1) GROUP BY state";
        let rows: Vec<(String, i64)> = on_pool!(self, pool => {
            sqlx::query_as(sql).bind(kind).fetch_all(pool).await?
        });
        let mut d = QueueDepth::default();
        for (state, n) in rows {
            let n = n as u64;
            match ItemState::parse(&state)? {
                ItemState::Queued => d.queued = n,
                ItemState::Leased => d.leased = n,
                ItemState::Done => d.done = n,
                ItemState::Dead => d.dead = n,
            }
        }
        Ok(d)
    }
}
