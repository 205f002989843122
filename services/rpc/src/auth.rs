//! The shared service token between the services: every gRPC call carries
//! `authorization: Bearer TOKEN` ([`ServiceToken`], a client interceptor) and every server
//! refuses a call without it ([`RequireToken`]) when a token is configured
//! (`ROBOTSMITH_SERVICE_TOKEN`). With none configured, calls go unchecked: a single process
//! on localhost, or a private network the operator vouches for.

use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::Interceptor;
use tonic::{Request, Status};

use crate::{ErrorCode, RpcError};

const KEY: &str = "authorization";

/// Adds the token to each outgoing call (nothing when there is none).
#[derive(Debug, Clone, Default)]
pub struct ServiceToken(Option<MetadataValue<Ascii>>);

impl ServiceToken {
    pub fn new(token: Option<&str>) -> Result<ServiceToken, RpcError> {
        match token.filter(|t| !t.is_empty()) {
            None => Ok(ServiceToken(None)),
            Some(t) => format!("Bearer {t}").parse().map(|v| ServiceToken(Some(v))).map_err(|_| {
                RpcError::invalid("service token", "must be visible ASCII characters")
            }),
        }
    }
}

impl Interceptor for ServiceToken {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        if let Some(v) = &self.0 {
            request.metadata_mut().insert(KEY, v.clone());
        }
        Ok(request)
    }
}

/// Refuses calls that do not carry the token (lets all through when there is none).
#[derive(Debug, Clone, Default)]
pub struct RequireToken(Option<String>);

impl RequireToken {
    pub fn new(token: Option<&str>) -> RequireToken {
        RequireToken(token.filter(|t| !t.is_empty()).map(|t| format!("Bearer {t}")))
    }
}

/// Equal bytes, in time that does not depend on where they first differ.
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

impl Interceptor for RequireToken {
    fn call(&mut self, request: Request<()>) -> Result<Request<()>, Status> {
        let Some(want) = &self.0 else { return Ok(request) };
        let given = request.metadata().get(KEY).map(|v| v.as_bytes()).unwrap_or_default();
        if same(given, want.as_bytes()) {
            Ok(request)
        } else {
            Err(RpcError::new(
                ErrorCode::Unauthenticated,
                "authorization: the service token is missing or wrong",
            )
            .into())
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_call_passes_only_with_the_token() {
        let mut require = RequireToken::new(Some("s3cret"));
        let mut send = ServiceToken::new(Some("s3cret")).unwrap();
        let mut wrong = ServiceToken::new(Some("other")).unwrap();
        assert!(require.call(send.call(Request::new(())).unwrap()).is_ok());
        let refused = require.call(wrong.call(Request::new(())).unwrap()).unwrap_err();
        assert_eq!(RpcError::from(refused).code, ErrorCode::Unauthenticated);
        assert!(require.call(Request::new(())).is_err());
        assert!(RequireToken::new(None).call(Request::new(())).is_ok());
        assert!(ServiceToken::new(Some("bad\nvalue")).is_err());
    }
}
