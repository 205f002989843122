//! Bearer API tokens: a secret is `rs_` and 32 random bytes (base64url), shown once when it
//! is made; the store keeps only its SHA-256, by which a request's token is looked up (and
//! cached for a few seconds). A token sees only its own jobs unless it is an admin's. Each
//! token has its own rate limit, a token bucket refilled at `rate_per_minute` holding ten
//! seconds' worth. With auth off (the embedded mode's explicit flag), every caller is an
//! anonymous admin.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use axum::extract::FromRequestParts;
use axum::http::header;
use axum::http::request::Parts;
use base64::Engine;
use rpc::ErrorCode;
use sha2::{Digest, Sha256};
use store::{Store, TokenRow, Tokens};

use crate::{ApiState, Problem};

/// How callers are told apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AuthMode {
    /// A bearer token on every /v1 call.
    Tokens,
    /// No auth: only for the embedded mode on localhost, started with an explicit flag.
    Open,
}

/// A new token's secret.
pub fn new_secret() -> Result<String, getrandom::Error> {
    let mut bytes = [0u8; 32];
    getrandom::fill(&mut bytes)?;
    Ok(format!("rs_{}", base64::engine::general_purpose::URL_SAFE_NO_PAD.encode(bytes)))
}

/// What the store keeps of a secret.
pub fn hash_secret(secret: &str) -> String {
    const HEX: &[u8; 16] = b"0123456789abcdef";
    let digest = Sha256::digest(secret.as_bytes());
    let mut out = String::with_capacity(64);
    for b in digest {
        out.push(HEX[(b >> 4) as usize] as char);
        out.push(HEX[(b & 15) as usize] as char);
    }
    out
}

/// Make a token: its row and the secret, which is not kept anywhere.
pub async fn create_token(
    store: &Store,
    name: &str,
    admin: bool,
    rate_per_minute: u32,
) -> Result<(TokenRow, String), store::StoreError> {
    let secret =
        new_secret().map_err(|e| store::StoreError::Invalid(format!("randomness: {e}")))?;
    let row = store.put_token(name, &hash_secret(&secret), admin, rate_per_minute).await?;
    Ok((row, secret))
}

/// Who is calling.
#[derive(Debug, Clone)]
pub struct Caller {
    /// None with auth off.
    pub token: Option<TokenRow>,
}

impl Caller {
    pub fn id(&self) -> Option<i64> {
        self.token.as_ref().map(|t| t.id)
    }

    pub fn admin(&self) -> bool {
        self.token.as_ref().is_none_or(|t| t.admin)
    }

    /// Whether this caller may see a job owned by `owner`.
    pub fn sees(&self, owner: Option<i64>) -> bool {
        self.admin() || (owner.is_some() && owner == self.id())
    }
}

/// How long a looked-up token is trusted before it is looked up again (a revoked token
/// stops working within this).
const CACHE_FOR: Duration = Duration::from_secs(5);

#[derive(Debug)]
struct Bucket {
    level: f64,
    at: Instant,
}

/// Token lookups and rate limits, per API process.
#[derive(Debug, Default)]
pub struct Gate {
    cache: Mutex<HashMap<String, (TokenRow, Instant)>>,
    buckets: Mutex<HashMap<i64, Bucket>>,
}

impl Gate {
    async fn lookup(&self, store: &Store, hash: &str) -> Result<Option<TokenRow>, Problem> {
        if let Ok(cache) = self.cache.lock()
            && let Some((row, at)) = cache.get(hash)
            && at.elapsed() < CACHE_FOR
        {
            return Ok(Some(row.clone()));
        }
        let row = store.token_by_hash(hash).await.map_err(Problem::store)?;
        if let (Some(row), Ok(mut cache)) = (&row, self.cache.lock()) {
            cache.insert(hash.to_string(), (row.clone(), Instant::now()));
        }
        Ok(row)
    }

    /// Take one request from the token's bucket; the seconds to wait when it is empty.
    pub fn take(&self, token: &TokenRow) -> Result<(), u64> {
        let per_second = token.rate_per_minute as f64 / 60.0;
        let capacity = (per_second * 10.0).max(1.0);
        let Ok(mut buckets) = self.buckets.lock() else { return Ok(()) };
        let now = Instant::now();
        let b = buckets.entry(token.id).or_insert(Bucket { level: capacity, at: now });
        b.level = (b.level + now.duration_since(b.at).as_secs_f64() * per_second).min(capacity);
        b.at = now;
        if b.level >= 1.0 {
            b.level -= 1.0;
            Ok(())
        } else {
            Err(((1.0 - b.level) / per_second).ceil().max(1.0) as u64)
        }
    }
}

impl FromRequestParts<ApiState> for Caller {
    type Rejection = Problem;

    async fn from_request_parts(parts: &mut Parts, state: &ApiState) -> Result<Caller, Problem> {
        if state.auth == AuthMode::Open {
            return Ok(Caller { token: None });
        }
        let unauthenticated = |why: &str| {
            Problem::new(ErrorCode::Unauthenticated, why.to_string()).with_field("Authorization")
        };
        let Some(value) = parts.headers.get(header::AUTHORIZATION) else {
            return Err(unauthenticated(
                "Authorization: a bearer token is required (robotsmith token create --name NAME)",
            ));
        };
        let secret = value
            .to_str()
            .ok()
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .ok_or_else(|| unauthenticated("Authorization: must be 'Bearer TOKEN'"))?;
        let token =
            state.gate.lookup(&state.store, &hash_secret(secret)).await?.ok_or_else(|| {
                unauthenticated("Authorization: the token is not valid or was revoked")
            })?;
        if let Err(wait) = state.gate.take(&token) {
            let mut p = Problem::new(
                ErrorCode::RateLimited,
                format!(
                    "token '{}': more than {} requests a minute; retry in {wait} s",
                    token.name, token.rate_per_minute
                ),
            );
            p.retry_after = Some(wait);
            return Err(p);
        }
        Ok(Caller { token: Some(token) })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn token(rate: u32) -> TokenRow {
        TokenRow {
            id: 1,
            name: "t".into(),
            admin: false,
            rate_per_minute: rate,
            created_ms: 0,
            revoked: false,
        }
    }

    #[test]
    fn secrets_are_random_and_hashed_stably() {
        let (a, b) = (new_secret().unwrap(), new_secret().unwrap());
        assert_ne!(a, b);
        assert!(a.starts_with("rs_") && a.len() == 46, "{a}");
        assert_eq!(hash_secret("x"), hash_secret("x"));
        assert_eq!(
            hash_secret("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn a_bucket_holds_ten_seconds_of_requests() {
        let gate = Gate::default();
        let t = token(60); // one a second, ten at once
        for _ in 0..10 {
            gate.take(&t).unwrap();
        }
        assert_eq!(gate.take(&t), Err(1));
        let caller = Caller { token: Some(t) };
        assert!(caller.sees(Some(1)) && !caller.sees(Some(2)) && !caller.sees(None));
        assert!(Caller { token: None }.sees(None));
    }
}
