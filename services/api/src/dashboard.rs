//! The dashboard's four files, embedded in the binary (no build step, no CDN): a job
//! list with a submit form, a job page that polls the API, and our WebGL viewer of the
//! tool's GLB.

use axum::Router;
use axum::http::header;
use axum::response::IntoResponse;
use axum::routing::get;

use crate::ApiState;

const INDEX: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const VIEWER_JS: &str = include_str!("../assets/viewer.js");
const APP_CSS: &str = include_str!("../assets/app.css");

fn file(media_type: &'static str, body: &'static str) -> impl IntoResponse {
    ([(header::CONTENT_TYPE, media_type), (header::CACHE_CONTROL, "no-cache")], body)
}

pub fn routes() -> Router<ApiState> {
    Router::new()
        .route("/", get(|| async { file("text/html; charset=utf-8", INDEX) }))
        .route("/assets/app.js", get(|| async { file("text/javascript; charset=utf-8", APP_JS) }))
        .route(
            "/assets/viewer.js",
            get(|| async { file("text/javascript; charset=utf-8", VIEWER_JS) }),
        )
        .route("/assets/app.css", get(|| async { file("text/css; charset=utf-8", APP_CSS) }))
}
