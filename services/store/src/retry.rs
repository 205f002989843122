//! Writes that must not be dropped: a store call retried while the store is away (a
//! restart, a failover), with backoff, and its last error handed back, so a caller decides
//! what a write that never landed means instead of ignoring it.

use std::future::Future;
use std::time::Duration;

use crate::{QueueError, StoreError};

/// Whether an error may pass if the call is made again.
pub trait Transient {
    fn is_transient(&self) -> bool;
}

impl Transient for StoreError {
    fn is_transient(&self) -> bool {
        matches!(self, StoreError::Db(_))
    }
}

impl Transient for QueueError {
    fn is_transient(&self) -> bool {
        matches!(self, QueueError::Store(e) if e.is_transient())
    }
}

/// How often and how patiently.
#[derive(Debug, Clone, Copy)]
pub struct Patience {
    pub tries: u32,
    pub first: Duration,
    pub most: Duration,
}

impl Default for Patience {
    /// About a minute in all: the length of a database restart.
    fn default() -> Patience {
        Patience { tries: 12, first: Duration::from_millis(200), most: Duration::from_secs(10) }
    }
}

/// `call` until it succeeds, fails for good, or `patience` runs out; the last result.
pub async fn retry<T, E, F, Fut>(patience: Patience, mut call: F) -> Result<T, E>
where
    E: Transient,
    F: FnMut() -> Fut,
    Fut: Future<Output = Result<T, E>>,
{
    let mut wait = patience.first;
    let mut tries = 1;
    loop {
        match call().await {
            Err(e) if e.is_transient() && tries < patience.tries => {
                tokio::time::sleep(wait).await;
                wait = (wait * 2).min(patience.most);
                tries += 1;
            }
            done => return done,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn quick(tries: u32) -> Patience {
        Patience { tries, first: Duration::from_millis(1), most: Duration::from_millis(2) }
    }

    #[tokio::test]
    async fn a_transient_error_is_retried_and_a_rule_is_not() {
        let mut calls = 0;
        let r: Result<u32, StoreError> = retry(quick(5), || {
            calls += 1;
            let n = calls;
            async move { if n < 3 { Err(StoreError::Db(sqlx::Error::PoolTimedOut)) } else { Ok(n) } }
        })
        .await;
        assert_eq!(r.unwrap(), 3);
        let mut calls = 0;
        let r: Result<(), StoreError> = retry(quick(5), || {
            calls += 1;
            async { Err(StoreError::Invalid("a rule".into())) }
        })
        .await;
        assert!(matches!(r, Err(StoreError::Invalid(_))));
        assert_eq!(calls, 1);
        // Patience runs out: the last error comes back.
        let mut calls = 0;
        let r: Result<(), QueueError> = retry(quick(4), || {
            calls += 1;
            async { Err(QueueError::Store(StoreError::Db(sqlx::Error::PoolTimedOut))) }
        })
        .await;
        assert!(r.unwrap_err().is_transient());
        assert_eq!(calls, 4);
    }
}
