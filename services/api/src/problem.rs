//! Errors as RFC 9457 problem documents (`application/problem+json`): the stable code from
//! [`rpc::ErrorCode`] (the one gRPC answers with), its HTTP status, a detail that names the
//! field and the rule, and the field on its own when there is one.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use rpc::{ErrorCode, RpcError};
use serde::Serialize;
use utoipa::ToSchema;

/// A problem, as the handlers make it (small, so `Result<_, Problem>` stays cheap); it
/// goes out as a [`ProblemDocument`].
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    pub code: ErrorCode,
    /// The HTTP status: the code's, unless set otherwise (405).
    pub status: u16,
    pub detail: String,
    pub field: Option<String>,
    pub retry_after: Option<u64>,
}

/// A problem document, as sent.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
#[schema(as = Problem)]
pub struct ProblemDocument {
    /// `https://robotsmith.dev/problems/CODE`.
    #[serde(rename = "type")]
    pub kind: String,
    pub title: String,
    pub status: u16,
    /// What went wrong, naming the field and the rule.
    pub detail: String,
    /// Stable: one of invalid_argument, not_found, conflict, unavailable, internal,
    /// unauthenticated, permission_denied, rate_limited, too_large.
    pub code: String,
    /// The field at fault, as a path (`options.population`, `task.scene.objects[0]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// Seconds to wait before retrying (rate limits).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub retry_after: Option<u64>,
}

impl Problem {
    pub fn new(code: ErrorCode, detail: impl Into<String>) -> Problem {
        Problem {
            code,
            status: code.http_status(),
            detail: detail.into(),
            field: None,
            retry_after: None,
        }
    }

    pub fn document(&self) -> ProblemDocument {
        ProblemDocument {
            kind: format!("https://robotsmith.dev/problems/{}", self.code.as_str()),
            title: self.code.title().into(),
            status: self.status,
            detail: self.detail.clone(),
            code: self.code.as_str().into(),
            field: self.field.clone(),
            retry_after: self.retry_after,
        }
    }

    /// `field: rule`, with the field kept apart too.
    pub fn invalid(field: &str, rule: impl std::fmt::Display) -> Problem {
        Problem::new(ErrorCode::InvalidArgument, format!("{field}: {rule}")).with_field(field)
    }

    pub fn with_field(mut self, field: &str) -> Problem {
        self.field = Some(field.to_string());
        self
    }

    pub fn not_found(what: impl Into<String>) -> Problem {
        Problem::new(ErrorCode::NotFound, what)
    }

    /// The store is away (retry) or broke. The cause (SQL text, a driver's message) goes
    /// to the log only; the client gets the code and an incident number to quote.
    pub fn store(e: store::StoreError) -> Problem {
        use store::Transient;
        let code = if e.is_transient() { ErrorCode::Unavailable } else { ErrorCode::Internal };
        Problem::internal(code, "the store", e)
    }

    /// A failure on our side: `what` failed, the cause logged under an incident number,
    /// which is all the client sees of it.
    pub fn internal(code: ErrorCode, what: &str, cause: impl std::fmt::Display) -> Problem {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        let incident = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        tracing::error!(incident, what, cause = %cause, "request failed");
        let detail = match code {
            ErrorCode::Unavailable => {
                format!("{what} is not answering; try again (incident {incident})")
            }
            _ => format!("{what} failed (incident {incident}, in the server's log)"),
        };
        Problem::new(code, detail)
    }
}

impl From<RpcError> for Problem {
    /// A service error; its message's `field:` prefix, when it has one, is the field.
    fn from(e: RpcError) -> Problem {
        let field = field_of(&e.message);
        let mut p = Problem::new(e.code, e.message);
        p.field = field;
        p
    }
}

/// The path before `: ` in a `field: rule` message, when it looks like a path.
pub fn field_of(message: &str) -> Option<String> {
    let (head, _) = message.split_once(": ")?;
    let plain =
        !head.is_empty() && head.chars().all(|c| c.is_ascii_alphanumeric() || "_.[]".contains(c));
    plain.then(|| head.to_string())
}

impl IntoResponse for Problem {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let body = serde_json::to_vec(&self.document()).unwrap_or_default();
        let mut response = (status, body).into_response();
        let headers = response.headers_mut();
        headers.insert(header::CONTENT_TYPE, HeaderValue::from_static("application/problem+json"));
        if let Some(s) = self.retry_after
            && let Ok(v) = HeaderValue::from_str(&s.to_string())
        {
            headers.insert(header::RETRY_AFTER, v);
        }
        response
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_service_error_keeps_its_code_and_field() {
        let p = Problem::from(RpcError::invalid("options.population", "must be within [2, 512]"));
        assert_eq!((p.status, p.code.as_str()), (400, "invalid_argument"));
        assert_eq!(p.field.as_deref(), Some("options.population"));
        let p = Problem::from(RpcError::new(ErrorCode::NotFound, "job 3 does not exist"));
        assert_eq!((p.status, p.field), (404, None));
        assert_eq!(
            field_of("task.scene.objects[0].size: must be positive").unwrap(),
            "task.scene.objects[0].size"
        );
        assert_eq!(field_of("the store: down"), None);
    }

    #[test]
    fn a_store_failure_reaches_the_client_without_its_cause() {
        let cause = sqlx::Error::Protocol("SELECT secret_hash FROM tokens".into());
        let p = Problem::store(store::StoreError::Db(cause));
        assert_eq!(p.code, ErrorCode::Unavailable);
        assert!(
            p.detail.starts_with("the store is not answering; try again (incident "),
            "{}",
            p.detail
        );
        assert!(!p.detail.contains("SELECT"), "{}", p.detail);
        let p = Problem::store(store::StoreError::Invalid("column \"x\" of relation jobs".into()));
        assert_eq!(p.code, ErrorCode::Internal);
        assert!(!p.detail.contains("relation"), "{}", p.detail);
    }
}
