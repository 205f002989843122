//! The REST API and the dashboard (axum). Researchers submit tasks, follow jobs through
//! design, build, plan, optimise and report, read each generation and candidate, and
//! download the tool; the dashboard at `/` is a page over the same endpoints. The API
//! writes submissions and cancels into the store (the orchestrator picks them up from the
//! queue) and reads everything else from it and from the artifact store.
//!
//! Every `/v1` call needs a bearer token unless auth is off (an explicit flag, loopback
//! only); `/healthz`, `/readyz`, `/v1/openapi.json` and the dashboard's files are open.
//! Errors are problem+json with the stable codes of [`rpc::ErrorCode`].

pub mod auth;
mod dashboard;
mod problem;
pub mod routes;

use std::sync::Arc;

use axum::Router;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use rpc::ErrorCode;
use store::{ArtifactStore, Store};
use utoipa::OpenApi;

pub use auth::{AuthMode, Caller, create_token, hash_secret};
pub use problem::Problem;

/// What every handler shares.
#[derive(Debug, Clone)]
pub struct ApiState {
    pub store: Store,
    pub artifacts: Arc<dyn ArtifactStore>,
    pub auth: AuthMode,
    pub gate: Arc<auth::Gate>,
    pub views: Arc<routes::ViewCache>,
}

impl ApiState {
    pub fn new(store: Store, artifacts: Arc<dyn ArtifactStore>, auth: AuthMode) -> ApiState {
        ApiState { store, artifacts, auth, gate: Arc::default(), views: Arc::default() }
    }
}

/// The OpenAPI document, from the handlers' annotations.
#[derive(OpenApi)]
#[openapi(
    info(title = "RobotSmith", description = "Design tools for robots: submit tasks, follow jobs, download tools."),
    paths(
        routes::healthz, routes::readyz, routes::me, routes::builtin_tasks, routes::submit,
        routes::list_jobs, routes::get_job, routes::generations, routes::candidates,
        routes::design, routes::artifacts, routes::artifact, routes::cancel,
    ),
    components(schemas(problem::ProblemDocument)),
    modifiers(&Bearer),
)]
#[derive(Debug)]
pub struct ApiDoc;

struct Bearer;

impl utoipa::Modify for Bearer {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

async fn openapi() -> Response {
    match ApiDoc::openapi().to_json() {
        Ok(text) => ([(header::CONTENT_TYPE, "application/json")], text).into_response(),
        Err(e) => Problem::internal(ErrorCode::Internal, "the OpenAPI document", e).into_response(),
    }
}

async fn not_found(uri: axum::http::Uri) -> Problem {
    Problem::not_found(format!("no such endpoint: {}", uri.path()))
}

async fn method_not_allowed(method: axum::http::Method, uri: axum::http::Uri) -> Problem {
    let mut p = Problem::new(
        ErrorCode::InvalidArgument,
        format!("method: {method} is not allowed on {}", uri.path()),
    )
    .with_field("method");
    p.status = StatusCode::METHOD_NOT_ALLOWED.as_u16();
    p
}

/// Headers on every answer: no sniffing, and the dashboard's content policy (its own
/// files only; images also from blob: URLs, made from fetched artifacts).
async fn secure(request: axum::extract::Request, next: axum::middleware::Next) -> Response {
    let mut response = next.run(request).await;
    let h = response.headers_mut();
    h.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'self'; img-src 'self' blob: data:; style-src 'self'; frame-ancestors 'none'",
        ),
    );
    response
}

/// The whole API: `/v1`, the health probes, the OpenAPI document and the dashboard.
pub fn router(state: ApiState) -> Router {
    Router::new()
        .route("/healthz", get(routes::healthz))
        .route("/readyz", get(routes::readyz))
        .route("/v1/openapi.json", get(openapi))
        .route("/v1/me", get(routes::me))
        .route("/v1/tasks/builtin", get(routes::builtin_tasks))
        .route("/v1/tasks", post(routes::submit))
        .route("/v1/jobs", get(routes::list_jobs))
        .route("/v1/jobs/{id}", get(routes::get_job))
        .route("/v1/jobs/{id}/generations", get(routes::generations))
        .route("/v1/jobs/{id}/candidates", get(routes::candidates))
        .route("/v1/jobs/{id}/design", get(routes::design))
        .route("/v1/jobs/{id}/artifacts", get(routes::artifacts))
        .route("/v1/jobs/{id}/artifacts/{*name}", get(routes::artifact))
        .route("/v1/jobs/{id}/cancel", post(routes::cancel))
        .merge(dashboard::routes())
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(axum::middleware::from_fn(secure))
        .with_state(state)
}
