//! The REST API through its router (a SQLite store per test) and over a real socket (the
//! machine's Postgres): every endpoint, its refusals as problem+json with field and code,
//! tokens and who sees which job, idempotent submission, pagination, ETags, rate limits.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::sync::Arc;

use api::{ApiState, AuthMode};
use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use serde_json::{Value, json};
use store::{CandidateRow, GenerationRow, Records, Store, Tokens};
use tower::ServiceExt;

const POSTGRES: &str = "postgres://postgres@127.0.0.1:5432/test";

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap()
}

/// A store in a temporary folder, its artifacts beside it.
struct Fixture {
    store: Store,
    dir: tempfile::TempDir,
    auth: AuthMode,
}

impl Fixture {
    async fn new(auth: AuthMode) -> Fixture {
        let dir = tempfile::tempdir().unwrap();
        let store =
            Store::connect(&format!("sqlite:{}", dir.path().join("s.db").display())).await.unwrap();
        Fixture { store, dir, auth }
    }

    fn state(&self) -> ApiState {
        let artifacts = Arc::new(store::LocalArtifacts::new(self.dir.path().join("artifacts")));
        ApiState::new(self.store.clone(), artifacts, self.auth)
    }

    async fn token(&self, name: &str, admin: bool, rate: u32) -> String {
        api::create_token(&self.store, name, admin, rate).await.unwrap().1
    }
}

/// A reply: status, headers and the body as JSON (or Null).
#[derive(Debug)]
struct Reply {
    status: StatusCode,
    headers: axum::http::HeaderMap,
    body: Vec<u8>,
}

impl Reply {
    fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or(Value::Null)
    }

    /// A problem document with this status and code; its JSON.
    fn problem(&self, status: u16, code: &str) -> Value {
        assert_eq!(self.status.as_u16(), status, "{}", String::from_utf8_lossy(&self.body));
        assert_eq!(self.headers[header::CONTENT_TYPE], "application/problem+json");
        let p = self.json();
        assert_eq!(p["code"], code, "{p}");
        assert_eq!(p["status"], status);
        assert_eq!(p["type"], format!("https://robotsmith.dev/problems/{code}"));
        p
    }
}

async fn call(state: &ApiState, request: Request<Body>) -> Reply {
    let response = api::router(state.clone()).oneshot(request).await.unwrap();
    let status = response.status();
    let headers = response.headers().clone();
    let body = axum::body::to_bytes(response.into_body(), usize::MAX).await.unwrap().to_vec();
    Reply { status, headers, body }
}

fn get(path: &str, token: Option<&str>) -> Request<Body> {
    let mut r = Request::get(path);
    if let Some(t) = token {
        r = r.header(header::AUTHORIZATION, format!("Bearer {t}"));
    }
    r.body(Body::empty()).unwrap()
}

fn post(
    path: &str,
    token: Option<&str>,
    key: Option<&str>,
    body: impl Into<Body>,
) -> Request<Body> {
    let mut r = Request::post(path).header(header::CONTENT_TYPE, "application/json");
    if let Some(t) = token {
        r = r.header(header::AUTHORIZATION, format!("Bearer {t}"));
    }
    if let Some(k) = key {
        r = r.header("idempotency-key", k);
    }
    r.body(body.into()).unwrap()
}

fn quick() -> Value {
    json!({"task": "reach", "options": {"generations": 1, "population": 2, "seed": 3}})
}

#[test]
fn the_probes_the_openapi_document_and_the_dashboard_are_open() {
    rt().block_on(async {
        let f = Fixture::new(AuthMode::Tokens).await;
        let s = f.state();
        let r = call(&s, get("/healthz", None)).await;
        assert_eq!((r.status, r.json()["status"].clone()), (StatusCode::OK, json!("ok")));
        let r = call(&s, get("/readyz", None)).await;
        assert_eq!((r.status, r.json()["store"].clone()), (StatusCode::OK, json!("sqlite")));
        let doc = call(&s, get("/v1/openapi.json", None)).await.json();
        let paths: Vec<&String> = doc["paths"].as_object().unwrap().keys().collect();
        for p in [
            "/healthz",
            "/readyz",
            "/v1/me",
            "/v1/tasks",
            "/v1/tasks/builtin",
            "/v1/jobs",
            "/v1/jobs/{id}",
            "/v1/jobs/{id}/generations",
            "/v1/jobs/{id}/candidates",
            "/v1/jobs/{id}/design",
            "/v1/jobs/{id}/artifacts",
            "/v1/jobs/{id}/artifacts/{name}",
            "/v1/jobs/{id}/cancel",
        ] {
            assert!(paths.iter().any(|k| *k == p), "{p} is documented: {paths:?}");
        }
        assert_eq!(doc["components"]["securitySchemes"]["bearer"]["scheme"], "bearer");
        let page = call(&s, get("/", None)).await;
        let html = String::from_utf8(page.body.clone()).unwrap();
        assert!(html.contains("/assets/app.js"), "{html}");
        assert!(page.headers[header::CONTENT_SECURITY_POLICY].to_str().unwrap().contains("'self'"));
        let js = call(&s, get("/assets/app.js", None)).await;
        assert_eq!(js.headers[header::CONTENT_TYPE], "text/javascript; charset=utf-8");
        let builtin = call(&s, get("/v1/tasks/builtin", None)).await.json();
        assert_eq!(builtin["tasks"].as_array().unwrap().len(), 9);
        assert_eq!(builtin["tasks"][0]["name"], "reach");
        assert!(!builtin["tasks"][0]["goal"].as_str().unwrap().is_empty());
        call(&s, get("/v1/nothing", None)).await.problem(404, "not_found");
        let r = call(&s, Request::delete("/v1/jobs").body(Body::empty()).unwrap()).await;
        assert_eq!(r.status, StatusCode::METHOD_NOT_ALLOWED);
        assert_eq!(r.json()["field"], "method");
    });
}

#[test]
fn every_v1_call_needs_a_live_token() {
    rt().block_on(async {
        let f = Fixture::new(AuthMode::Tokens).await;
        let s = f.state();
        let alice = f.token("alice", false, 600).await;
        let p = call(&s, get("/v1/jobs", None)).await.problem(401, "unauthenticated");
        assert_eq!(p["field"], "Authorization");
        let p =
            call(&s, get("/v1/jobs", Some("rs_not_a_token"))).await.problem(401, "unauthenticated");
        assert!(p["detail"].as_str().unwrap().contains("not valid"), "{p}");
        let basic = Request::get("/v1/jobs")
            .header(header::AUTHORIZATION, "Basic YTpi")
            .body(Body::empty())
            .unwrap();
        let p = call(&s, basic).await.problem(401, "unauthenticated");
        assert!(p["detail"].as_str().unwrap().contains("Bearer TOKEN"), "{p}");
        call(&s, post("/v1/tasks", None, None, quick().to_string()))
            .await
            .problem(401, "unauthenticated");
        let me = call(&s, get("/v1/me", Some(&alice))).await.json();
        assert_eq!(me, json!({"auth": "token", "name": "alice", "admin": false}));
        assert!(f.store.revoke_token("alice").await.unwrap());
        // A new process (no cache) refuses the revoked token at once.
        call(&f.state(), get("/v1/me", Some(&alice))).await.problem(401, "unauthenticated");
        // The store holds only the hash.
        assert!(f.store.token_by_hash(&alice).await.unwrap().is_none());
    });
}

#[test]
fn submissions_are_checked_by_field_and_idempotent_per_token() {
    rt().block_on(async {
        let f = Fixture::new(AuthMode::Tokens).await;
        let s = f.state();
        let (alice, bob) = (f.token("alice", false, 600).await, f.token("bob", false, 600).await);
        let r = call(&s, post("/v1/tasks", Some(&alice), Some("k1"), quick().to_string())).await;
        assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
        let first = r.json();
        assert_eq!(first["created"], true);
        assert_eq!(r.headers[header::LOCATION], format!("/v1/jobs/{}", first["job_id"]));
        let again =
            call(&s, post("/v1/tasks", Some(&alice), Some("k1"), quick().to_string())).await;
        assert_eq!(again.status, StatusCode::OK);
        assert_eq!(
            (again.json()["job_id"].clone(), again.json()["created"].clone()),
            (first["job_id"].clone(), json!(false))
        );
        // The same key with another body is a conflict; another token's key is its own.
        let other = json!({"task": "reach", "options": {"seed": 4}}).to_string();
        let p = call(&s, post("/v1/tasks", Some(&alice), Some("k1"), other))
            .await
            .problem(409, "conflict");
        assert_eq!(p["field"], "Idempotency-Key");
        let theirs = call(&s, post("/v1/tasks", Some(&bob), Some("k1"), quick().to_string())).await;
        assert_eq!(theirs.status, StatusCode::CREATED);
        assert_ne!(theirs.json()["job_id"], first["job_id"]);
        // A body must say it is JSON: a valid document sent as text/plain, or with no
        // Content-Type, is 415 and stores nothing; a charset parameter is fine.
        let typed = |content_type: Option<&str>| {
            let mut r =
                Request::post("/v1/tasks").header(header::AUTHORIZATION, format!("Bearer {alice}"));
            if let Some(t) = content_type {
                r = r.header(header::CONTENT_TYPE, t);
            }
            r.body(Body::from(quick().to_string())).unwrap()
        };
        for refused in [Some("text/plain"), None, Some("application/jsonx")] {
            let r = call(&s, typed(refused)).await;
            assert_eq!(r.status, StatusCode::UNSUPPORTED_MEDIA_TYPE, "{refused:?}");
            assert_eq!(r.headers[header::CONTENT_TYPE], "application/problem+json");
            let p = r.json();
            assert_eq!(
                (p["status"].clone(), p["field"].clone()),
                (json!(415), json!("Content-Type"))
            );
            assert!(p["detail"].as_str().unwrap().contains("application/json"), "{p}");
        }
        assert_eq!(f.store.jobs(store::JobQuery::newest(10)).await.unwrap().len(), 2);
        let r = call(&s, typed(Some("application/json; charset=utf-8"))).await;
        assert_eq!(r.status, StatusCode::CREATED, "{}", String::from_utf8_lossy(&r.body));
        assert_eq!(f.store.jobs(store::JobQuery::newest(10)).await.unwrap().len(), 3);
        // The stored options are run's defaults with the given ones.
        let job =
            call(&s, get(&format!("/v1/jobs/{}", first["job_id"]), Some(&alice))).await.json();
        assert_eq!(job["options"]["population"], 2);
        assert_eq!(job["options"]["coarse"], 2.0);
        assert_eq!(
            (job["state"].clone(), job["stage"].clone()),
            (json!("queued"), json!("design"))
        );

        let refused = |body: String| {
            let s = s.clone();
            let alice = alice.clone();
            async move {
                call(&s, post("/v1/tasks", Some(&alice), None, body))
                    .await
                    .problem(400, "invalid_argument")
            }
        };
        let p = refused(json!({"task": "juggle"}).to_string()).await;
        assert_eq!(p["field"], "task");
        assert!(p["detail"].as_str().unwrap().contains("no built-in task 'juggle'"), "{p}");
        // A task document with a wrong field: its path, under `task`.
        let mut doc = serde_json::to_value(tasks::TaskSpec::builtin("reach").unwrap()).unwrap();
        doc["tool"]["mass"] = json!("heavy");
        let p = refused(json!({"task": doc}).to_string()).await;
        assert_eq!(p["field"], "task.tool.mass", "{p}");
        let mut doc = serde_json::to_value(tasks::TaskSpec::builtin("reach").unwrap()).unwrap();
        doc["tool"]["mass"] = json!(-1.0);
        let p = refused(json!({"task": doc}).to_string()).await;
        assert!(p["field"].as_str().unwrap().starts_with("task."), "{p}");
        let p = refused(json!({"task": "reach", "options": {"population": 1}}).to_string()).await;
        assert_eq!(p["field"], "options.population");
        assert!(p["detail"].as_str().unwrap().contains("must be within [2, 512], got 1"), "{p}");
        let p = refused(json!({"task": "reach", "options": {"colour": "red"}}).to_string()).await;
        assert_eq!(p["field"], "options.colour");
        assert!(p["detail"].as_str().unwrap().contains("colour"), "{p}");
        let p = refused(json!({"task": "reach", "options": {"seed": -1}}).to_string()).await;
        assert_eq!(p["field"], "options.seed", "{p}");
        assert_eq!(refused("{".into()).await["field"], "body");
        assert_eq!(refused(json!({"task": 42}).to_string()).await["field"], "task");
        assert_eq!(refused(json!({}).to_string()).await["field"], "task");
        assert_eq!(
            refused(json!({"task": "reach", "extra": 1}).to_string()).await["field"],
            "extra"
        );
        let big = format!("{{\"task\": \"{}\"}}", "x".repeat(2 << 20));
        let p =
            call(&s, post("/v1/tasks", Some(&alice), None, big)).await.problem(413, "too_large");
        assert_eq!(p["field"], "body");
        let long_key = "k".repeat(201);
        let p = call(&s, post("/v1/tasks", Some(&alice), Some(&long_key), quick().to_string()))
            .await
            .problem(400, "invalid_argument");
        assert_eq!(p["field"], "Idempotency-Key");
        // Nothing was made by the refused ones.
        assert_eq!(f.store.jobs(store::JobQuery::newest(10)).await.unwrap().len(), 3);
    });
}

#[test]
fn a_token_sees_its_own_jobs_and_an_admin_sees_all() {
    rt().block_on(async {
        let f = Fixture::new(AuthMode::Tokens).await;
        let s = f.state();
        let (alice, bob) = (f.token("alice", false, 600).await, f.token("bob", false, 600).await);
        let root = f.token("root", true, 600).await;
        let job = call(&s, post("/v1/tasks", Some(&alice), None, quick().to_string())).await.json()
            ["job_id"]
            .clone();
        let path = format!("/v1/jobs/{job}");
        assert_eq!(call(&s, get(&path, Some(&alice))).await.status, StatusCode::OK);
        let p = call(&s, get(&path, Some(&bob))).await.problem(404, "not_found");
        assert_eq!(p["detail"], format!("job {job} does not exist"), "as absent as a missing one");
        for tail in ["generations", "design", "artifacts", "candidates?generation=0"] {
            call(&s, get(&format!("{path}/{tail}"), Some(&bob))).await.problem(404, "not_found");
        }
        call(&s, post(&format!("{path}/cancel"), Some(&bob), None, ""))
            .await
            .problem(404, "not_found");
        assert_eq!(call(&s, get(&path, Some(&root))).await.status, StatusCode::OK);
        assert_eq!(call(&s, get("/v1/jobs", Some(&bob))).await.json()["jobs"], json!([]));
        assert_eq!(call(&s, get("/v1/jobs", Some(&root))).await.json()["jobs"][0]["id"], job);
        call(&s, get("/v1/jobs/0", Some(&alice))).await.problem(400, "invalid_argument");
        let p = call(&s, get("/v1/jobs/abc", Some(&alice))).await.problem(400, "invalid_argument");
        assert_eq!(p["field"], "id");
        call(&s, get("/v1/jobs/999", Some(&root))).await.problem(404, "not_found");
    });
}

#[test]
fn jobs_are_paged_newest_first_and_bad_pages_are_refused() {
    rt().block_on(async {
        let f = Fixture::new(AuthMode::Tokens).await;
        let s = f.state();
        let alice = f.token("alice", false, 600).await;
        let mut ids = Vec::new();
        for seed in 0..5 {
            let body = json!({"task": "reach", "options": {"seed": seed}}).to_string();
            ids.push(
                call(&s, post("/v1/tasks", Some(&alice), None, body)).await.json()["job_id"]
                    .as_i64()
                    .unwrap(),
            );
        }
        ids.reverse();
        let mut seen = Vec::new();
        let mut next = Some("/v1/jobs?limit=2".to_string());
        while let Some(url) = next {
            let page = call(&s, get(&url, Some(&alice))).await.json();
            let jobs = page["jobs"].as_array().unwrap();
            assert!(jobs.len() <= 2);
            seen.extend(jobs.iter().map(|j| j["id"].as_i64().unwrap()));
            next = page["next"].as_str().map(String::from);
        }
        assert_eq!(seen, ids);
        for (q, field) in [
            ("limit=0", "limit"),
            ("limit=101", "limit"),
            ("limit=x", "limit"),
            ("before=-1", "before"),
        ] {
            let p = call(&s, get(&format!("/v1/jobs?{q}"), Some(&alice)))
                .await
                .problem(400, "invalid_argument");
            assert_eq!(p["field"], field, "{q}");
        }
    });
}

#[test]
fn a_job_reads_back_with_its_generations_design_and_artifacts_and_polls_by_etag() {
    rt().block_on(async {
        let f = Fixture::new(AuthMode::Tokens).await;
        let s = f.state();
        let alice = f.token("alice", false, 600).await;
        let id = call(&s, post("/v1/tasks", Some(&alice), None, quick().to_string())).await.json()
            ["job_id"]
            .as_i64()
            .unwrap();
        let path = format!("/v1/jobs/{id}");
        call(&s, get(&format!("{path}/design"), Some(&alice))).await.problem(404, "not_found");
        let first = call(&s, get(&path, Some(&alice))).await;
        let etag = first.headers[header::ETAG].to_str().unwrap().to_string();
        assert!(etag.starts_with("W/\""), "{etag}");
        assert_eq!(first.json()["best_score"], Value::Null);
        let polled = Request::get(&path)
            .header(header::AUTHORIZATION, format!("Bearer {alice}"))
            .header(header::IF_NONE_MATCH, &etag)
            .body(Body::empty())
            .unwrap();
        let r = call(&s, polled).await;
        assert_eq!(r.status, StatusCode::NOT_MODIFIED);
        assert!(r.body.is_empty());

        // What an orchestrator leaves: the design, a generation, its candidates, artifacts.
        f.store.set_job(id, store::JobStatus::Running, "optimise", None, None).await.unwrap();
        f.store
            .put_design(id, &json!({"note": "a hook", "proposal": null, "candidate": {}}))
            .await
            .unwrap();
        let generation = GenerationRow {
            index: 0,
            checkpoint: json!({"best_evaluation": {"score": {"p": 0.75}}}),
            best: 0.7,
            mean: 0.5,
            worst: 0.25,
        };
        let candidate = |i: u32, score: f64| CandidateRow {
            index: i,
            parameters: json!([0.1, 0.2]),
            score: Some(score),
            status: "scored".into(),
            reason: None,
            worker: Some("w1".into()),
            seconds: Some(1.5),
        };
        f.store
            .record_generation(id, &generation, &[candidate(0, 0.7), candidate(1, 0.25)])
            .await
            .unwrap();
        let artifacts = store::LocalArtifacts::new(f.dir.path().join("artifacts"));
        let location =
            store::ArtifactStore::put(&artifacts, id, "renders/iso.png", b"\x89PNG...").unwrap();
        f.store.put_artifact(id, "renders/iso.png", "image/png", &location, 7).await.unwrap();
        let location = store::ArtifactStore::put(&artifacts, id, "tool.stl", b"solid").unwrap();
        f.store.put_artifact(id, "tool.stl", "model/stl", &location, 5).await.unwrap();

        // A view is at most FRESH_FOR old.
        tokio::time::sleep(api::routes::FRESH_FOR * 2).await;
        let r = call(&s, get(&path, Some(&alice))).await;
        assert_eq!(r.status, StatusCode::OK);
        assert_ne!(r.headers[header::ETAG].to_str().unwrap(), etag, "a change is a new tag");
        let job = r.json();
        assert_eq!(
            (job["stage"].clone(), job["generations_done"].clone()),
            (json!("optimise"), json!(1))
        );
        assert_eq!((job["progress"].clone(), job["best_score"].clone()), (json!(1.0), json!(0.75)));
        let g = call(&s, get(&format!("{path}/generations"), Some(&alice))).await.json();
        assert_eq!(
            g,
            json!({"generations": [{"index": 0, "best": 0.7, "mean": 0.5, "worst": 0.25}]})
        );
        let c =
            call(&s, get(&format!("{path}/candidates?generation=0"), Some(&alice))).await.json();
        assert_eq!(c["candidates"].as_array().unwrap().len(), 2);
        assert_eq!(
            (c["candidates"][1]["score"].clone(), c["candidates"][1]["worker"].clone()),
            (json!(0.25), json!("w1"))
        );
        let p = call(&s, get(&format!("{path}/candidates"), Some(&alice)))
            .await
            .problem(400, "invalid_argument");
        assert_eq!(p["field"], "generation");
        call(&s, get(&format!("{path}/candidates?generation=-2"), Some(&alice)))
            .await
            .problem(400, "invalid_argument");
        call(&s, get(&format!("{path}/candidates?generation=5"), Some(&alice)))
            .await
            .problem(404, "not_found");
        let d = call(&s, get(&format!("{path}/design"), Some(&alice))).await.json();
        assert_eq!(d["note"], "a hook");
        let list = call(&s, get(&format!("{path}/artifacts"), Some(&alice))).await.json();
        assert_eq!(list["artifacts"][0]["url"], format!("/v1/jobs/{id}/artifacts/renders/iso.png"));
        let png = call(&s, get(&format!("{path}/artifacts/renders/iso.png"), Some(&alice))).await;
        assert_eq!((png.status, png.body.as_slice()), (StatusCode::OK, b"\x89PNG...".as_slice()));
        assert_eq!(png.headers[header::CONTENT_TYPE], "image/png");
        let stl = call(&s, get(&format!("{path}/artifacts/tool.stl"), Some(&alice))).await;
        assert_eq!(stl.headers[header::CONTENT_DISPOSITION], "attachment; filename=\"tool.stl\"");
        call(&s, get(&format!("{path}/artifacts/../../etc/passwd"), Some(&alice)))
            .await
            .problem(404, "not_found");
        call(&s, get(&format!("{path}/artifacts/tool.obj"), Some(&alice)))
            .await
            .problem(404, "not_found");

        // Cancel: once, then it has ended; the queued start is withdrawn.
        let r = call(&s, post(&format!("{path}/cancel"), Some(&alice), None, "")).await;
        assert_eq!(r.status, StatusCode::ACCEPTED);
        assert_eq!(r.json()["state"], "canceled");
        let p = call(&s, post(&format!("{path}/cancel"), Some(&alice), None, ""))
            .await
            .problem(409, "conflict");
        assert!(p["detail"].as_str().unwrap().contains("already ended (canceled)"), "{p}");
        assert_eq!(store::Queue::depth(&f.store, Some("job")).await.unwrap().queued, 0);
    });
}

#[test]
fn each_token_has_its_own_rate_limit() {
    rt().block_on(async {
        let f = Fixture::new(AuthMode::Tokens).await;
        let s = f.state();
        // Six a minute: a bucket of one request.
        let slow = f.token("slow", false, 6).await;
        let fast = f.token("fast", false, 600).await;
        assert_eq!(call(&s, get("/v1/jobs", Some(&slow))).await.status, StatusCode::OK);
        let r = call(&s, get("/v1/jobs", Some(&slow))).await;
        let p = r.problem(429, "rate_limited");
        assert_eq!(r.headers[header::RETRY_AFTER], "10");
        assert_eq!(p["retry_after"], 10);
        assert!(p["detail"].as_str().unwrap().contains("token 'slow'"), "{p}");
        assert_eq!(call(&s, get("/v1/jobs", Some(&fast))).await.status, StatusCode::OK);
    });
}

#[test]
fn with_auth_off_anyone_is_an_admin() {
    rt().block_on(async {
        let f = Fixture::new(AuthMode::Open).await;
        let s = f.state();
        assert_eq!(call(&s, get("/v1/me", None)).await.json()["auth"], "open");
        let r = call(&s, post("/v1/tasks", None, Some("k"), quick().to_string())).await;
        assert_eq!(r.status, StatusCode::CREATED);
        let job = r.json()["job_id"].clone();
        assert_eq!(call(&s, get(&format!("/v1/jobs/{job}"), None)).await.json()["task"], "reach");
    });
}

/// Over a real socket against Postgres: the same answers as through the router.
#[test]
fn over_a_socket_on_postgres() {
    rt().block_on(async {
        let schema = format!("api_{}", std::process::id());
        let store =
            Store::connect_with(POSTGRES, Some(&schema)).await.expect("Postgres at 127.0.0.1:5432");
        let dir = tempfile::tempdir().unwrap();
        let state = ApiState::new(
            store.clone(),
            Arc::new(store::LocalArtifacts::new(dir.path())),
            AuthMode::Tokens,
        );
        let (_, secret) = api::create_token(&store, "alice", false, 600).await.unwrap();
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let base = format!("http://{}", listener.local_addr().unwrap());
        tokio::spawn(async move { axum::serve(listener, api::router(state)).await });
        let client = reqwest::Client::new();
        let r = client.get(format!("{base}/readyz")).send().await.unwrap();
        assert_eq!(r.json::<Value>().await.unwrap()["store"], "postgres");
        let r = client
            .post(format!("{base}/v1/tasks"))
            .bearer_auth(&secret)
            .header("idempotency-key", "socket")
            .json(&quick())
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 201);
        let job = r.json::<Value>().await.unwrap()["job_id"].clone();
        let r =
            client.get(format!("{base}/v1/jobs/{job}")).bearer_auth(&secret).send().await.unwrap();
        assert_eq!(r.status(), 200);
        let etag = r.headers()["etag"].clone();
        assert_eq!(r.json::<Value>().await.unwrap()["state"], "queued");
        let r = client
            .get(format!("{base}/v1/jobs/{job}"))
            .bearer_auth(&secret)
            .header("if-none-match", etag)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 304);
        let r = client.get(format!("{base}/v1/jobs/{job}")).send().await.unwrap();
        assert_eq!(r.status(), 401);
        assert_eq!(r.headers()["content-type"], "application/problem+json");
        let r = client
            .get(format!("{base}/v1/jobs?limit=500"))
            .bearer_auth(&secret)
            .send()
            .await
            .unwrap();
        assert_eq!(r.json::<Value>().await.unwrap()["field"], "limit");
        let r = client
            .post(format!("{base}/v1/jobs/{job}/cancel"))
            .bearer_auth(&secret)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 202);
        store.close().await;
        Store::drop_schema(POSTGRES, &schema).await.unwrap();
    });
}
