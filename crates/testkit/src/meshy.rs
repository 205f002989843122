//! A scripted server on 127.0.0.1 that speaks Meshy's text-to-3D API over real HTTP:
//! `POST /openapi/v2/text-to-3d` creates a task (or answers with the scripted errors first),
//! `GET /openapi/v2/text-to-3d/{id}` reports it IN_PROGRESS for a set number of polls and
//! then as scripted (SUCCEEDED with model URLs, FAILED or CANCELED), and `/files/...` serves
//! the model. A test harness: it panics on what it cannot do.
#![allow(clippy::unwrap_used)]

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex};

use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde_json::{Value, json};

/// How a task ends.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// SUCCEEDED, with the files it offers (a missing one has an empty URL).
    Succeed {
        glb: Option<Vec<u8>>,
        obj: Option<String>,
    },
    Fail(String),
    Cancel,
}

/// A canned error reply to a create request.
#[derive(Debug, Clone)]
pub struct CreateError {
    pub status: u16,
    pub body: Value,
    pub retry_after: Option<u32>,
}

#[derive(Debug)]
struct Tasks {
    create_errors: VecDeque<CreateError>,
    polls_before_done: usize,
    outcome: Outcome,
    polls: HashMap<String, usize>,
    created: Vec<Value>,
    authorization: Vec<Option<String>>,
    base: String,
}

/// The running server; it stops with the test process.
#[derive(Debug, Clone)]
pub struct MeshyServer {
    addr: std::net::SocketAddr,
    state: Arc<Mutex<Tasks>>,
}

impl MeshyServer {
    pub fn start(
        create_errors: Vec<CreateError>,
        polls_before_done: usize,
        outcome: Outcome,
    ) -> MeshyServer {
        let state = Arc::new(Mutex::new(Tasks {
            create_errors: create_errors.into(),
            polls_before_done,
            outcome,
            polls: HashMap::new(),
            created: Vec::new(),
            authorization: Vec::new(),
            base: String::new(),
        }));
        let app = Router::new()
            .route("/openapi/v2/text-to-3d", post(create))
            .route("/openapi/v2/text-to-3d/{id}", get(poll))
            .route("/files/{name}", get(file))
            .with_state(state.clone());
        let addr = crate::serve(app);
        state.lock().unwrap().base = format!("http://{addr}");
        MeshyServer { addr, state }
    }

    pub fn base_url(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// Tasks finish after this many more polls from now on.
    pub fn finish_after(&self, polls: usize) {
        let mut s = self.state.lock().unwrap();
        s.polls_before_done = polls;
        s.polls.values_mut().for_each(|p| *p = 0);
    }

    /// The bodies of the create requests that made a task.
    pub fn created(&self) -> Vec<Value> {
        self.state.lock().unwrap().created.clone()
    }

    /// Every request's Authorization header, in order.
    pub fn authorization(&self) -> Vec<Option<String>> {
        self.state.lock().unwrap().authorization.clone()
    }

    /// Polls seen per task id.
    pub fn polls(&self, id: &str) -> usize {
        self.state.lock().unwrap().polls.get(id).copied().unwrap_or(0)
    }
}

fn auth(s: &mut Tasks, headers: &HeaderMap) {
    s.authorization
        .push(headers.get("authorization").and_then(|v| v.to_str().ok()).map(str::to_string));
}

async fn create(
    State(state): State<Arc<Mutex<Tasks>>>,
    headers: HeaderMap,
    body: String,
) -> Response {
    let mut s = state.lock().unwrap();
    auth(&mut s, &headers);
    if let Some(e) = s.create_errors.pop_front() {
        let mut r = (StatusCode::from_u16(e.status).unwrap(), e.body.to_string()).into_response();
        if let Some(secs) = e.retry_after {
            r.headers_mut().insert("retry-after", HeaderValue::from(secs));
        }
        return r;
    }
    let body: Value = serde_json::from_str(&body).unwrap_or(Value::Null);
    if body["mode"] != "preview" || !body["prompt"].is_string() {
        return (
            StatusCode::BAD_REQUEST,
            json!({"message": "mode and prompt are required"}).to_string(),
        )
            .into_response();
    }
    s.created.push(body);
    let id = format!("task-{}", s.created.len());
    s.polls.insert(id.clone(), 0);
    (StatusCode::ACCEPTED, json!({ "result": id }).to_string()).into_response()
}

async fn poll(
    State(state): State<Arc<Mutex<Tasks>>>,
    headers: HeaderMap,
    Path(id): Path<String>,
) -> Response {
    let mut s = state.lock().unwrap();
    auth(&mut s, &headers);
    let before = s.polls_before_done;
    let base = s.base.clone();
    let outcome = s.outcome.clone();
    let Some(n) = s.polls.get_mut(&id) else {
        return (StatusCode::NOT_FOUND, json!({"message": "Task not found"}).to_string())
            .into_response();
    };
    *n += 1;
    let body = if *n <= before {
        json!({ "id": id, "status": "IN_PROGRESS", "progress": 40, "model_urls": {} })
    } else {
        match outcome {
            Outcome::Succeed { glb, obj } => json!({
                "id": id, "status": "SUCCEEDED", "progress": 100,
                "model_urls": {
                    "glb": if glb.is_some() { format!("{base}/files/{id}.glb") } else { String::new() },
                    "obj": if obj.is_some() { format!("{base}/files/{id}.obj") } else { String::new() },
                    "fbx": "", "usdz": "",
                },
                "task_error": { "message": "" },
            }),
            Outcome::Fail(message) => {
                json!({ "id": id, "status": "FAILED", "progress": 0, "task_error": { "message": message } })
            }
            Outcome::Cancel => {
                json!({ "id": id, "status": "CANCELED", "progress": 0, "task_error": { "message": "" } })
            }
        }
    };
    (StatusCode::OK, body.to_string()).into_response()
}

async fn file(State(state): State<Arc<Mutex<Tasks>>>, Path(name): Path<String>) -> Response {
    let s = state.lock().unwrap();
    match (&s.outcome, name.rsplit('.').next()) {
        (Outcome::Succeed { glb: Some(bytes), .. }, Some("glb")) => {
            (StatusCode::OK, bytes.clone()).into_response()
        }
        (Outcome::Succeed { obj: Some(text), .. }, Some("obj")) => {
            (StatusCode::OK, text.clone()).into_response()
        }
        _ => StatusCode::NOT_FOUND.into_response(),
    }
}

/// A closed box as OBJ text, `size` along x, y, z, centred at the origin.
pub fn box_obj(size: [f64; 3]) -> String {
    let [x, y, z] = size.map(|s| s / 2.0);
    let mut out = String::new();
    for i in 0..8 {
        let p = [
            if i & 1 == 0 { -x } else { x },
            if i & 2 == 0 { -y } else { y },
            if i & 4 == 0 { -z } else { z },
        ];
        out.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
    }
    // Outward-facing quads as pairs of triangles (1-based).
    for f in [[1, 3, 4, 2], [5, 6, 8, 7], [1, 2, 6, 5], [3, 7, 8, 4], [1, 5, 7, 3], [2, 4, 8, 6]] {
        out.push_str(&format!("f {} {} {}\nf {} {} {}\n", f[0], f[1], f[2], f[0], f[2], f[3]));
    }
    out
}
