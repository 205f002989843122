//! The store: tasks, jobs, CMA-ES generations and their candidates, artifacts, and the work
//! queue, in Postgres (fleets) or SQLite (the embedded default), through sqlx. The schema
//! is the store's (`migrations/`), applied when it connects.
//!
//! The queue is a table: enqueue is transactional; a claim takes the oldest ready job of a
//! kind (`FOR UPDATE SKIP LOCKED` on Postgres, so concurrent claimers never wait on each
//! other or take the same row; SQLite serialises writers), raises its attempts and its
//! fencing token and leases it until an expiry. Heartbeats extend the lease; completing,
//! failing or heartbeating with a token that is not the current lease's, or after the lease
//! ran out, is [`QueueError::Stale`] and changes nothing. Expired leases are put back
//! (`reap`), and a job whose attempts are spent goes to the dead state instead. Failures
//! are retried after an exponential backoff with jitter. Every time is the database's clock
//! in unix milliseconds, so workers on machines with skewed clocks agree.

mod artifacts;
mod queue;
mod records;
pub mod retry;
mod tokens;

use std::str::FromStr;
use std::time::Duration;

pub use artifacts::{ArtifactStore, LocalArtifacts};
pub use queue::{
    FailOutcome, ItemState, Lease, NewItem, Queue, QueueDepth, QueueError, QueueItem, RetryPolicy,
};
pub use records::{
    Cancel, CandidateRow, GenerationRow, GenerationScores, JobQuery, JobStatus, Records, Submitted,
    TaskRow,
};
pub use retry::{Patience, Transient, retry};
pub use tokens::{TokenRow, Tokens};

/// The queue's kinds of item: a job's own item (its orchestrator holds it while the job
/// runs) and a rollout (a sim worker holds it while it simulates).
pub const JOB_KIND: &str = "job";
pub const ROLLOUT_KIND: &str = "rollout";

/// Why a store call failed.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database: {0}")]
    Db(#[from] sqlx::Error),
    #[error("migrations: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    #[error("the database URL '{0}' is neither sqlite:PATH nor postgres://...")]
    Url(String),
    #[error("{0}")]
    Invalid(String),
    /// The job was canceled: it is not moved again.
    #[error("job {0} was canceled")]
    Canceled(i64),
    /// A name that must be unique is taken.
    #[error("{0}")]
    Taken(String),
}

pub type StoreResult<T> = Result<T, StoreError>;

/// A schema name goes into SQL text (it cannot be bound), so only plain identifiers pass.
fn check_schema(schema: &str) -> StoreResult<()> {
    if schema.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        Ok(())
    } else {
        Err(StoreError::Invalid(format!("schema '{schema}': letters, digits and _ only")))
    }
}

/// Which database, and its pool.
#[derive(Debug, Clone)]
pub(crate) enum Backend {
    Postgres(sqlx::PgPool),
    Sqlite(sqlx::SqlitePool),
}

/// The store over one database.
#[derive(Debug, Clone)]
pub struct Store {
    pub(crate) backend: Backend,
}

/// Run the same code on whichever pool the store has (the query builders are generic over
/// the database; each arm is compiled for its own).
macro_rules! on_pool {
    ($store:expr, $pool:ident => $body:expr) => {
        match &$store.backend {
            $crate::Backend::Postgres($pool) => $body,
            $crate::Backend::Sqlite($pool) => $body,
        }
    };
}
pub(crate) use on_pool;

impl Store {
    /// Connect to `url` (`postgres://...`, or `sqlite:PATH`, created if missing) and apply
    /// the migrations.
    pub async fn connect(url: &str) -> StoreResult<Store> {
        Store::connect_with(url, None).await
    }

    /// As [`Store::connect`], on Postgres inside `schema` (created if missing): one database
    /// can hold many independent stores (the tests use one each).
    pub async fn connect_with(url: &str, schema: Option<&str>) -> StoreResult<Store> {
        let store = if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            let mut options = sqlx::postgres::PgConnectOptions::from_str(url)?;
            if let Some(schema) = schema {
                check_schema(schema)?;
                let pool = sqlx::postgres::PgPoolOptions::new()
                    .max_connections(1)
                    .connect_with(options.clone())
                    .await?;
                sqlx::query(&format!("CREATE SCHEMA IF NOT EXISTS {schema}"))
                    .execute(&pool)
                    .await?;
                pool.close().await;
                options = options.options([("search_path", schema)]);
            }
            let pool = sqlx::postgres::PgPoolOptions::new()
                .max_connections(16)
                .acquire_timeout(Duration::from_secs(10))
                .connect_with(options)
                .await?;
            Store { backend: Backend::Postgres(pool) }
        } else if let Some(path) = url.strip_prefix("sqlite:") {
            let options = sqlx::sqlite::SqliteConnectOptions::from_str(&format!("sqlite:{path}"))?
                .create_if_missing(true)
                .journal_mode(sqlx::sqlite::SqliteJournalMode::Wal)
                .busy_timeout(Duration::from_secs(10))
                .foreign_keys(true);
            let pool = sqlx::sqlite::SqlitePoolOptions::new()
                .max_connections(4)
                .connect_with(options)
                .await?;
            Store { backend: Backend::Sqlite(pool) }
        } else {
            return Err(StoreError::Url(url.into()));
        };
        store.migrate().await?;
        Ok(store)
    }

    /// Drop a Postgres schema made by [`Store::connect_with`] and everything in it (a test's
    /// tear-down).
    pub async fn drop_schema(url: &str, schema: &str) -> StoreResult<()> {
        check_schema(schema)?;
        let pool = sqlx::postgres::PgPoolOptions::new().max_connections(1).connect(url).await?;
        sqlx::query(&format!("DROP SCHEMA IF EXISTS {schema} CASCADE")).execute(&pool).await?;
        pool.close().await;
        Ok(())
    }

    /// Apply the migrations not yet applied (idempotent).
    pub async fn migrate(&self) -> StoreResult<()> {
        match &self.backend {
            Backend::Postgres(p) => sqlx::migrate!("../../migrations/postgres").run(p).await?,
            Backend::Sqlite(p) => sqlx::migrate!("../../migrations/sqlite").run(p).await?,
        }
        Ok(())
    }

    /// `postgres` or `sqlite`.
    pub fn backend_name(&self) -> &'static str {
        match self.backend {
            Backend::Postgres(_) => "postgres",
            Backend::Sqlite(_) => "sqlite",
        }
    }

    /// The database's clock, unix milliseconds, as SQL.
    pub(crate) fn now_sql(&self) -> &'static str {
        match self.backend {
            Backend::Postgres(_) => "(extract(epoch from clock_timestamp()) * 1000)::bigint",
            Backend::Sqlite(_) => "CAST((julianday('now') - 2440587.5) * 86400000.0 AS INTEGER)",
        }
    }

    /// The database's clock now, unix milliseconds.
    pub async fn now_ms(&self) -> StoreResult<i64> {
        let sql = format!("SELECT {}", self.now_sql());
        let now: i64 = on_pool!(self, p => sqlx::query_scalar(&sql).fetch_one(p).await?);
        Ok(now)
    }

    pub async fn close(&self) {
        on_pool!(self, p => p.close().await)
    }
}
