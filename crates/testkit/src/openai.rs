//! A scripted server on 127.0.0.1 that speaks the OpenAI-compatible chat protocol over real
//! HTTP: each request gets the next canned reply (status, headers, body, delay), and every
//! request is kept for the test to look at. A test harness: it panics on what it cannot do.
#![allow(clippy::unwrap_used)]

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::Router;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{HeaderMap, HeaderName, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use serde_json::{Value, json};

/// One scripted reply.
#[derive(Debug, Clone)]
pub struct Canned {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: String,
    pub delay: Duration,
}

impl Canned {
    /// A completion whose message is `content`, finished normally.
    pub fn ok(content: String) -> Canned {
        Canned::json(completion(&content, "stop"))
    }

    pub fn json(body: Value) -> Canned {
        Canned { status: 200, headers: Vec::new(), body: body.to_string(), delay: Duration::ZERO }
    }

    pub fn status(status: u16, body: Value) -> Canned {
        Canned { status, headers: Vec::new(), body: body.to_string(), delay: Duration::ZERO }
    }

    pub fn header(mut self, name: &str, value: &str) -> Canned {
        self.headers.push((name.into(), value.into()));
        self
    }

    pub fn after(mut self, delay: Duration) -> Canned {
        self.delay = delay;
        self
    }
}

/// A chat completion as OpenAI returns it, with 100 prompt and 50 completion tokens.
pub fn completion(content: &str, finish_reason: &str) -> Value {
    json!({
        "id": "chatcmpl-test",
        "object": "chat.completion",
        "created": 0,
        "model": "test",
        "choices": [{
            "index": 0,
            "message": { "role": "assistant", "content": content },
            "finish_reason": finish_reason,
        }],
        "usage": { "prompt_tokens": 100, "completion_tokens": 50, "total_tokens": 150 },
    })
}

/// A request as the server saw it.
#[derive(Debug, Clone)]
pub struct Seen {
    pub body: Value,
    pub authorization: Option<String>,
    pub at: Instant,
}

#[derive(Debug, Default)]
struct Script {
    replies: Mutex<VecDeque<Canned>>,
    seen: Mutex<Vec<Seen>>,
}

/// The running server; it stops with the test process.
#[derive(Debug)]
pub struct Server {
    addr: std::net::SocketAddr,
    script: Arc<Script>,
}

impl Server {
    pub fn start(replies: Vec<Canned>) -> Server {
        let script = Arc::new(Script { replies: Mutex::new(replies.into()), ..Script::default() });
        let app =
            Router::new().route("/v1/chat/completions", post(chat)).with_state(script.clone());
        Server { addr: crate::serve(app), script }
    }

    /// What a client's `base_url` is.
    pub fn base_url(&self) -> String {
        format!("http://{}/v1", self.addr)
    }

    pub fn requests(&self) -> Vec<Seen> {
        self.script.seen.lock().unwrap().clone()
    }
}

async fn chat(State(script): State<Arc<Script>>, headers: HeaderMap, body: Bytes) -> Response {
    let parsed: Value = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => {
            return (StatusCode::BAD_REQUEST, format!("{{\"error\":{{\"message\":\"{e}\"}}}}"))
                .into_response();
        }
    };
    let authorization =
        headers.get("authorization").and_then(|v| v.to_str().ok()).map(str::to_string);
    script.seen.lock().unwrap().push(Seen { body: parsed, authorization, at: Instant::now() });
    let next = script.replies.lock().unwrap().pop_front();
    let Some(canned) = next else {
        return (
            StatusCode::INTERNAL_SERVER_ERROR,
            "{\"error\":{\"message\":\"script exhausted\"}}",
        )
            .into_response();
    };
    tokio::time::sleep(canned.delay).await;
    let mut response = (StatusCode::from_u16(canned.status).unwrap(), canned.body).into_response();
    let h = response.headers_mut();
    h.insert("content-type", HeaderValue::from_static("application/json"));
    for (k, v) in canned.headers {
        h.insert(HeaderName::try_from(k).unwrap(), HeaderValue::try_from(v).unwrap());
    }
    response
}
