//! API tokens as the store keeps them: a name, the SHA-256 of the secret (never the secret),
//! whether it is an admin's, and its rate limit. Making and checking secrets is the API's.

use crate::{Store, StoreError, StoreResult, on_pool};

/// A token as stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TokenRow {
    pub id: i64,
    pub name: String,
    pub admin: bool,
    pub rate_per_minute: u32,
    pub created_ms: i64,
    pub revoked: bool,
}

/// The tokens' operations.
#[allow(async_fn_in_trait)]
pub trait Tokens {
    /// Keep a new token by its hash; [`StoreError::Taken`] when the name is in use.
    async fn put_token(
        &self,
        name: &str,
        hash: &str,
        admin: bool,
        rate_per_minute: u32,
    ) -> StoreResult<TokenRow>;
    /// The live (not revoked) token with this hash.
    async fn token_by_hash(&self, hash: &str) -> StoreResult<Option<TokenRow>>;
    /// Every token, oldest first.
    async fn tokens(&self) -> StoreResult<Vec<TokenRow>>;
    /// Revoke a token by name; false when there is no live token of that name.
    async fn revoke_token(&self, name: &str) -> StoreResult<bool>;
}

const SELECT: &str = "SELECT id, name, CAST(admin AS BIGINT), CAST(rate_per_minute AS BIGINT), created_ms, revoked_ms FROM tokens";
type Row = (i64, String, i64, i64, i64, Option<i64>);

fn to_row(r: Row) -> TokenRow {
    TokenRow {
        id: r.0,
        name: r.1,
        admin: r.2 != 0,
        rate_per_minute: r.3.clamp(0, u32::MAX as i64) as u32,
        created_ms: r.4,
        revoked: r.5.is_some(),
    }
}

impl Tokens for Store {
    async fn put_token(
        &self,
        name: &str,
        hash: &str,
        admin: bool,
        rate_per_minute: u32,
    ) -> StoreResult<TokenRow> {
        if name.trim().is_empty() || name.len() > 100 {
            return Err(StoreError::Invalid(format!(
                "name: must be 1 to 100 characters, got {}",
                name.len()
            )));
        }
        if rate_per_minute == 0 {
            return Err(StoreError::Invalid("rate_per_minute: must be at least 1".into()));
        }
        let sql = format!(
            "INSERT INTO tokens (name, hash, admin, rate_per_minute, created_ms) \
             VALUES ($1, $2, $3, $4, {}) RETURNING id",
            self.now_sql()
        );
        let inserted: Result<i64, sqlx::Error> = on_pool!(self, pool => {
            sqlx::query_scalar(&sql)
                .bind(name)
                .bind(hash)
                .bind(admin as i32)
                .bind(rate_per_minute as i64)
                .fetch_one(pool)
                .await
        });
        let id = match inserted {
            Ok(id) => id,
            Err(sqlx::Error::Database(e)) if e.is_unique_violation() => {
                return Err(StoreError::Taken(format!("name: a token named '{name}' exists")));
            }
            Err(e) => return Err(e.into()),
        };
        let sql = format!("{SELECT} WHERE id = $1");
        let row: Row = on_pool!(self, pool => sqlx::query_as(&sql).bind(id).fetch_one(pool).await?);
        Ok(to_row(row))
    }

    async fn token_by_hash(&self, hash: &str) -> StoreResult<Option<TokenRow>> {
        let sql = format!("{SELECT} WHERE hash = $1 AND revoked_ms IS NULL");
        let row: Option<Row> =
            on_pool!(self, pool => sqlx::query_as(&sql).bind(hash).fetch_optional(pool).await?);
        Ok(row.map(to_row))
    }

    async fn tokens(&self) -> StoreResult<Vec<TokenRow>> {
        let sql = format!("{SELECT} ORDER BY id");
        let rows: Vec<Row> = on_pool!(self, pool => sqlx::query_as(&sql).fetch_all(pool).await?);
        Ok(rows.into_iter().map(to_row).collect())
    }

    async fn revoke_token(&self, name: &str) -> StoreResult<bool> {
        let sql = format!(
            "UPDATE tokens SET revoked_ms = {} WHERE name = $1 AND revoked_ms IS NULL",
            self.now_sql()
        );
        let n = on_pool!(self, pool => sqlx::query(&sql).bind(name).execute(pool).await?.rows_affected());
        Ok(n == 1)
    }
}
