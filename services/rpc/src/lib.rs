//! The gRPC contracts of the services (`proto/robotsmith/v1`), generated at build time, and
//! the one error type they all answer with: a stable [`ErrorCode`] carried as a gRPC status
//! code plus the `robotsmith-code` metadata entry, and a message that names the field and
//! the rule. The REST API maps the same codes to HTTP statuses. Also the processes'
//! Prometheus [`Metrics`].

pub mod auth;
pub mod metrics;

pub use auth::{RequireToken, ServiceToken};
pub use metrics::Metrics;

/// A client channel that carries the service token.
pub type Authed =
    tonic::service::interceptor::InterceptedService<tonic::transport::Channel, ServiceToken>;

/// The generated messages, clients (`*_client`) and servers (`*_server`).
#[allow(missing_debug_implementations, unused_qualifications, clippy::all)]
pub mod v1 {
    tonic::include_proto!("robotsmith.v1");
}

use serde_json::Value;

/// The metadata key of the stable error code.
pub const CODE_KEY: &str = "robotsmith-code";

/// What went wrong, stably named: clients branch on these, never on messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorCode {
    /// The request breaks a rule; the message names the field.
    InvalidArgument,
    /// No such task, job or artifact.
    NotFound,
    /// Already exists with other content.
    Conflict,
    /// The service or its database cannot be reached now; retry.
    Unavailable,
    /// A bug or a broken invariant on the server.
    Internal,
    /// No credentials, or ones that are not (or no longer) valid.
    Unauthenticated,
    /// Valid credentials that may not do this.
    PermissionDenied,
    /// Too many requests for the caller's rate limit; retry after the time given.
    RateLimited,
    /// The request is larger than the limit.
    TooLarge,
}

impl ErrorCode {
    /// Every code, for tables and round trips.
    pub const ALL: [ErrorCode; 9] = [
        ErrorCode::InvalidArgument,
        ErrorCode::NotFound,
        ErrorCode::Conflict,
        ErrorCode::Unavailable,
        ErrorCode::Internal,
        ErrorCode::Unauthenticated,
        ErrorCode::PermissionDenied,
        ErrorCode::RateLimited,
        ErrorCode::TooLarge,
    ];

    /// The code by its name.
    pub fn parse(name: &str) -> Option<ErrorCode> {
        ErrorCode::ALL.into_iter().find(|k| k.as_str() == name)
    }

    /// A short title for people (problem+json's `title`).
    pub fn title(self) -> &'static str {
        match self {
            ErrorCode::InvalidArgument => "Invalid argument",
            ErrorCode::NotFound => "Not found",
            ErrorCode::Conflict => "Conflict",
            ErrorCode::Unavailable => "Unavailable",
            ErrorCode::Internal => "Internal error",
            ErrorCode::Unauthenticated => "Unauthenticated",
            ErrorCode::PermissionDenied => "Permission denied",
            ErrorCode::RateLimited => "Rate limited",
            ErrorCode::TooLarge => "Too large",
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            ErrorCode::InvalidArgument => "invalid_argument",
            ErrorCode::NotFound => "not_found",
            ErrorCode::Conflict => "conflict",
            ErrorCode::Unavailable => "unavailable",
            ErrorCode::Internal => "internal",
            ErrorCode::Unauthenticated => "unauthenticated",
            ErrorCode::PermissionDenied => "permission_denied",
            ErrorCode::RateLimited => "rate_limited",
            ErrorCode::TooLarge => "too_large",
        }
    }

    fn grpc(self) -> tonic::Code {
        match self {
            ErrorCode::InvalidArgument => tonic::Code::InvalidArgument,
            ErrorCode::NotFound => tonic::Code::NotFound,
            ErrorCode::Conflict => tonic::Code::AlreadyExists,
            ErrorCode::Unavailable => tonic::Code::Unavailable,
            ErrorCode::Internal => tonic::Code::Internal,
            ErrorCode::Unauthenticated => tonic::Code::Unauthenticated,
            ErrorCode::PermissionDenied => tonic::Code::PermissionDenied,
            ErrorCode::RateLimited | ErrorCode::TooLarge => tonic::Code::ResourceExhausted,
        }
    }

    /// The HTTP status the REST API answers with.
    pub fn http_status(self) -> u16 {
        match self {
            ErrorCode::InvalidArgument => 400,
            ErrorCode::NotFound => 404,
            ErrorCode::Conflict => 409,
            ErrorCode::Unavailable => 503,
            ErrorCode::Internal => 500,
            ErrorCode::Unauthenticated => 401,
            ErrorCode::PermissionDenied => 403,
            ErrorCode::RateLimited => 429,
            ErrorCode::TooLarge => 413,
        }
    }

    fn from_grpc(code: tonic::Code) -> ErrorCode {
        match code {
            tonic::Code::InvalidArgument | tonic::Code::OutOfRange => ErrorCode::InvalidArgument,
            tonic::Code::NotFound => ErrorCode::NotFound,
            tonic::Code::AlreadyExists => ErrorCode::Conflict,
            tonic::Code::Unavailable | tonic::Code::DeadlineExceeded => ErrorCode::Unavailable,
            tonic::Code::Unauthenticated => ErrorCode::Unauthenticated,
            tonic::Code::PermissionDenied => ErrorCode::PermissionDenied,
            tonic::Code::ResourceExhausted => ErrorCode::RateLimited,
            _ => ErrorCode::Internal,
        }
    }
}

/// A service error: its code and a message for people.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message} ({})", code.as_str())]
pub struct RpcError {
    pub code: ErrorCode,
    pub message: String,
}

impl RpcError {
    pub fn new(code: ErrorCode, message: impl Into<String>) -> RpcError {
        RpcError { code, message: message.into() }
    }

    /// `field: rule`.
    pub fn invalid(field: &str, rule: impl std::fmt::Display) -> RpcError {
        RpcError::new(ErrorCode::InvalidArgument, format!("{field}: {rule}"))
    }

    pub fn internal(message: impl std::fmt::Display) -> RpcError {
        RpcError::new(ErrorCode::Internal, message.to_string())
    }
}

impl From<RpcError> for tonic::Status {
    fn from(e: RpcError) -> tonic::Status {
        let mut status = tonic::Status::new(e.code.grpc(), e.message);
        if let Ok(v) = e.code.as_str().parse() {
            status.metadata_mut().insert(CODE_KEY, v);
        }
        status
    }
}

impl From<tonic::Status> for RpcError {
    fn from(s: tonic::Status) -> RpcError {
        let named =
            s.metadata().get(CODE_KEY).and_then(|v| v.to_str().ok()).and_then(ErrorCode::parse);
        RpcError {
            code: named.unwrap_or_else(|| ErrorCode::from_grpc(s.code())),
            message: s.message().to_string(),
        }
    }
}

/// Parse a JSON document of a request's `field` into `T`, naming the field and serde's
/// path-bearing reason when it does not fit.
pub fn parse_json<T: serde::de::DeserializeOwned>(field: &str, text: &str) -> Result<T, RpcError> {
    let value: Value = serde_json::from_str(text)
        .map_err(|e| RpcError::invalid(field, format!("is not JSON: {e}")))?;
    serde_json::from_value(value).map_err(|e| RpcError::invalid(field, e))
}

/// `value` as JSON text (the types here always serialise).
pub fn to_json<T: serde::Serialize>(value: &T) -> Result<String, RpcError> {
    serde_json::to_string(value).map_err(|e| RpcError::internal(format!("serialising: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_survive_a_status_round_trip() {
        for code in ErrorCode::ALL {
            let status: tonic::Status = RpcError::new(code, "why").into();
            let back = RpcError::from(status);
            assert_eq!(back.code, code);
            assert_eq!(back.message, "why");
        }
        // A status from elsewhere (no metadata) maps by its gRPC code.
        let bare = tonic::Status::unavailable("down");
        assert_eq!(RpcError::from(bare).code, ErrorCode::Unavailable);
    }

    #[test]
    fn bad_json_names_the_field() {
        let e = parse_json::<Vec<u32>>("task_json", "{").unwrap_err();
        assert_eq!(e.code, ErrorCode::InvalidArgument);
        assert!(e.message.starts_with("task_json: is not JSON"), "{}", e.message);
        let e = parse_json::<Vec<u32>>("task_json", "{\"a\": 1}").unwrap_err();
        assert!(e.message.starts_with("task_json: invalid type"), "{}", e.message);
    }
}
