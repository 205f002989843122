//! The REST handlers: submitting tasks, reading jobs (each only by its owner or an admin),
//! their generations, candidates, design and artifacts, and canceling them. Each handler's
//! `#[utoipa::path]` is its entry in the OpenAPI document.

use axum::body::{Body, Bytes};
use axum::extract::{Path, RawQuery, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use pipeline::JobOptions;
use rpc::ErrorCode;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};
use store::{Cancel, JobQuery, Records, TaskRow};
use utoipa::ToSchema;

use crate::auth::{AuthMode, Caller};
use crate::problem::ProblemDocument;
use crate::{ApiState, Problem};

/// The largest request body taken (a task document is a few KB).
pub const MAX_BODY: usize = 1 << 20;
/// The longest idempotency key taken.
const MAX_KEY: usize = 200;
/// Jobs a page: the default and the most.
const PAGE: u32 = 20;
const MAX_PAGE: u32 = 100;

/// A job as the API shows it.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct JobView {
    pub id: i64,
    pub task: String,
    /// queued, running, done, failed or canceled.
    pub state: String,
    /// design, build, plan, optimise, report or finished.
    pub stage: String,
    pub generations_done: u32,
    pub generations: u32,
    /// The share of the search done, 0 to 1 (1 once done).
    pub progress: f64,
    /// The best score so far (the search's, the start's included); once done, the best
    /// scored on the task as written.
    pub best_score: Option<f64>,
    pub error: Option<String>,
    /// The options it runs with (`robotsmith run`'s knobs).
    #[schema(value_type = Object)]
    pub options: Value,
    pub created_ms: i64,
    pub updated_ms: i64,
    /// The report, once done.
    #[schema(value_type = Option<Object>)]
    pub result: Option<Value>,
}

/// A page of jobs, newest first.
#[derive(Debug, Serialize, ToSchema)]
pub struct JobPage {
    pub jobs: Vec<JobView>,
    /// The next page's URL; null on the last.
    pub next: Option<String>,
}

/// One generation's scores.
#[derive(Debug, Serialize, ToSchema)]
pub struct GenerationView {
    pub index: u32,
    pub best: f64,
    pub mean: f64,
    pub worst: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Generations {
    pub generations: Vec<GenerationView>,
}

/// One candidate of a generation.
#[derive(Debug, Serialize, ToSchema)]
pub struct CandidateView {
    pub index: u32,
    /// The CMA-ES point (tool and plan parameters).
    #[schema(value_type = Object)]
    pub parameters: Value,
    pub score: Option<f64>,
    /// scored or failed.
    pub status: String,
    pub reason: Option<String>,
    pub worker: Option<String>,
    pub seconds: Option<f64>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Candidates {
    pub generation: u32,
    pub candidates: Vec<CandidateView>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ArtifactView {
    /// `tool.stl`, `renders/iso.png`, ...
    pub name: String,
    pub media_type: String,
    pub bytes: u64,
    pub url: String,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Artifacts {
    pub artifacts: Vec<ArtifactView>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct BuiltinTask {
    pub name: String,
    pub goal: String,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct BuiltinTasks {
    pub tasks: Vec<BuiltinTask>,
}

/// The schema of `task`: a built-in task's name or a whole task document.
fn task_schema() -> utoipa::openapi::schema::Schema {
    use utoipa::openapi::schema::{ObjectBuilder, OneOfBuilder, Schema, Type};
    Schema::OneOf(
        OneOfBuilder::new()
            .item(
                ObjectBuilder::new()
                    .schema_type(Type::String)
                    .enum_values(Some(tasks::task::BUILTIN))
                    .description(Some("A built-in task's name")),
            )
            .item(
                ObjectBuilder::new().schema_type(Type::Object).description(Some("A task document")),
            )
            .build(),
    )
}

/// The schema of `options`, from [`JobOptions`]'s own bounds and defaults, so that it
/// cannot drift from the rules the body is checked by; each option left out takes its
/// default, and an unknown one is refused.
fn options_schema() -> utoipa::openapi::schema::Schema {
    use pipeline::job::{MAX_GENERATIONS, MAX_POPULATION};
    use utoipa::openapi::schema::{
        AdditionalProperties, KnownFormat, ObjectBuilder, Schema, SchemaFormat, SchemaType, Type,
    };
    let d = JobOptions::default();
    let of = |kind: Type, default: Value, text: &str| {
        ObjectBuilder::new().schema_type(kind).default(Some(default)).description(Some(text))
    };
    let methods: Vec<&str> = pipeline::Method::ALL.iter().map(|m| m.name()).collect();
    Schema::Object(
        ObjectBuilder::new()
            // null, as leaving `options` out, takes every default.
            .schema_type(SchemaType::from_iter([Type::Object, Type::Null]))
            .description(Some("A job's options; each left out takes its default"))
            .property(
                "seed",
                of(Type::Integer, json!(d.seed), "The search's seed")
                    .format(Some(SchemaFormat::KnownFormat(KnownFormat::Int64)))
                    .minimum(Some(0)),
            )
            .property(
                "generations",
                of(Type::Integer, json!(d.generations), "CMA-ES generations")
                    .minimum(Some(0))
                    .maximum(Some(MAX_GENERATIONS)),
            )
            .property(
                "population",
                of(Type::Integer, json!(d.population), "Candidates per generation")
                    .minimum(Some(2))
                    .maximum(Some(MAX_POPULATION)),
            )
            .property(
                "coarse",
                of(Type::Number, json!(d.coarse), "Search on an MPM grid this many times coarser")
                    .minimum(Some(*tasks::COARSE.start()))
                    .maximum(Some(*tasks::COARSE.end())),
            )
            .property(
                "freeze_tool",
                of(Type::Boolean, json!(d.freeze_tool), "Keep the tool as designed"),
            )
            .property("render", of(Type::Boolean, json!(d.render), "Render the best tool"))
            .property(
                "method",
                of(Type::String, json!(d.method.name()), "A row of the paper's tables")
                    .enum_values(Some(methods)),
            )
            .property(
                "sigma0",
                of(Type::Number, json!(d.sigma0), "CMA-ES's initial step, normalised")
                    .exclusive_minimum(Some(0.0))
                    .maximum(Some(1.0)),
            )
            .additional_properties(Some(AdditionalProperties::FreeForm(false)))
            .build(),
    )
}

/// `POST /v1/tasks`'s body.
#[derive(Debug, Deserialize, ToSchema)]
#[allow(dead_code)] // the schema's
pub struct SubmitBody {
    #[schema(schema_with = task_schema)]
    pub task: Value,
    #[schema(schema_with = options_schema)]
    pub options: Option<Value>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Submitted {
    pub job_id: i64,
    /// False when the Idempotency-Key had been used: this is the first submission's job.
    pub created: bool,
    pub url: String,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Me {
    /// `token` or `open` (auth off).
    pub auth: String,
    pub name: Option<String>,
    pub admin: bool,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Health {
    pub status: String,
    /// The store's backend (readyz).
    pub store: Option<String>,
}

fn json_response<T: Serialize>(status: StatusCode, value: &T) -> Response {
    match serde_json::to_vec(value) {
        Ok(body) => (status, [(header::CONTENT_TYPE, "application/json")], body).into_response(),
        Err(e) => Problem::internal(ErrorCode::Internal, "serialising", e).into_response(),
    }
}

/// A JSON reply with a weak ETag of its bytes; `304 Not Modified` when the client's
/// `If-None-Match` already names it (cheap polling).
fn tagged<T: Serialize>(headers: &HeaderMap, value: &T) -> Response {
    match Tagged::of(value) {
        Ok(t) => t.reply(headers),
        Err(p) => p.into_response(),
    }
}

/// A serialised JSON answer and its weak ETag.
#[derive(Debug, Clone)]
pub struct Tagged {
    body: Bytes,
    etag: HeaderValue,
}

impl Tagged {
    fn of<T: Serialize>(value: &T) -> Result<Tagged, Problem> {
        let body = serde_json::to_vec(value)
            .map_err(|e| Problem::internal(ErrorCode::Internal, "serialising", e))?;
        let digest = Sha256::digest(&body);
        let tag: String = digest[..8].iter().map(|b| format!("{b:02x}")).collect();
        let etag = HeaderValue::from_str(&format!("W/\"{tag}\""))
            .map_err(|e| Problem::internal(ErrorCode::Internal, "the ETag", e))?;
        Ok(Tagged { body: Bytes::from(body), etag })
    }

    fn reply(&self, headers: &HeaderMap) -> Response {
        let etag = self.etag.to_str().unwrap_or_default();
        let matches = headers
            .get(header::IF_NONE_MATCH)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|v| v.split(',').any(|t| t.trim() == etag || t.trim() == "*"));
        let mut response = if matches {
            StatusCode::NOT_MODIFIED.into_response()
        } else {
            (StatusCode::OK, [(header::CONTENT_TYPE, "application/json")], self.body.clone())
                .into_response()
        };
        response.headers_mut().insert(header::ETAG, self.etag.clone());
        response
    }
}

/// Job views by job, each with the version it was made at and when that was last found
/// current. A poll within [`FRESH_FOR`] of the last check is answered from memory; later,
/// one indexed lookup (`Records::job_version`) tells whether the view still holds, and
/// only a changed job is read and built again. So a view is at most `FRESH_FOR` old, and a
/// hundred dashboards polling one job cost the store ten lookups a second.
#[derive(Debug, Default)]
pub struct ViewCache {
    views: std::sync::Mutex<std::collections::HashMap<i64, CachedView>>,
}

#[derive(Debug, Clone)]
struct CachedView {
    version: i64,
    owner: Option<i64>,
    tagged: Tagged,
    checked: std::time::Instant,
}

/// How long a view found current is served without asking the store again.
pub const FRESH_FOR: std::time::Duration = std::time::Duration::from_millis(100);
/// Views kept at most; past it the cache starts again (a poll then rebuilds once).
const CACHED_VIEWS: usize = 4096;

impl ViewCache {
    fn get(&self, job_id: i64) -> Option<CachedView> {
        self.views.lock().ok()?.get(&job_id).cloned()
    }

    fn put(&self, job_id: i64, view: CachedView) {
        if let Ok(mut views) = self.views.lock() {
            if views.len() >= CACHED_VIEWS {
                views.clear();
            }
            views.insert(job_id, view);
        }
    }
}

/// A path's job id.
fn job_id(raw: &str) -> Result<i64, Problem> {
    raw.parse::<i64>()
        .ok()
        .filter(|id| *id >= 1)
        .ok_or_else(|| Problem::invalid("id", format!("must be a positive integer, got '{raw}'")))
}

/// The query's parameters (only ASCII values are wanted here).
fn query_params(raw: &Option<String>) -> Vec<(String, String)> {
    raw.as_deref()
        .unwrap_or("")
        .split('&')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            (k.to_string(), v.to_string())
        })
        .collect()
}

/// An integer query parameter within `range`, or `None` when absent.
fn int_param(
    params: &[(String, String)],
    name: &str,
    range: std::ops::RangeInclusive<i64>,
) -> Result<Option<i64>, Problem> {
    let Some((_, v)) = params.iter().find(|(k, _)| k == name) else { return Ok(None) };
    match v.parse::<i64>() {
        Ok(n) if range.contains(&n) => Ok(Some(n)),
        _ => Err(Problem::invalid(
            name,
            format!("must be an integer within [{}, {}], got '{v}'", range.start(), range.end()),
        )),
    }
}

/// The job, when the caller may see it; someone else's job is as absent as a missing one.
async fn owned(state: &ApiState, caller: &Caller, raw: &str) -> Result<TaskRow, Problem> {
    let id = job_id(raw)?;
    let missing = || Problem::not_found(format!("job {id} does not exist"));
    let record = state.store.job_record(id).await.map_err(Problem::store)?.ok_or_else(missing)?;
    if caller.sees(record.owner) { Ok(record) } else { Err(missing()) }
}

/// The view of a job: its record, its generation count and its best so far.
async fn view(state: &ApiState, record: TaskRow) -> Result<JobView, Problem> {
    let id = record.job_id;
    let options: JobOptions = serde_json::from_value(record.options.clone()).unwrap_or_default();
    let last = state.store.last_generation(id).await.map_err(Problem::store)?;
    let done = last.as_ref().map_or(0, |g| g.index + 1);
    let checkpoint = last.as_ref().map(|g| &g.checkpoint);
    let best = pipeline::job::best_so_far(record.result.as_ref(), checkpoint);
    let progress = if record.state == store::JobStatus::Done {
        1.0
    } else if options.generations == 0 {
        0.0
    } else {
        (done as f64 / options.generations as f64).min(1.0)
    };
    Ok(JobView {
        id,
        task: record.task_name,
        state: record.state.to_string(),
        stage: record.stage,
        generations_done: done,
        generations: options.generations,
        progress,
        best_score: best,
        error: record.error,
        options: record.options,
        created_ms: record.created_ms,
        updated_ms: record.updated_ms,
        result: record.result,
    })
}

#[utoipa::path(get, path = "/healthz", tag = "health",
    responses((status = 200, description = "The process is up", body = Health)))]
pub async fn healthz() -> Response {
    json_response(StatusCode::OK, &Health { status: "ok".into(), store: None })
}

#[utoipa::path(get, path = "/readyz", tag = "health",
    responses(
        (status = 200, description = "The store answers", body = Health),
        (status = 503, description = "The store does not answer", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn readyz(State(state): State<ApiState>) -> Response {
    match state.store.now_ms().await {
        Ok(_) => json_response(
            StatusCode::OK,
            &Health { status: "ready".into(), store: Some(state.store.backend_name().into()) },
        ),
        Err(e) => Problem::store(e).into_response(),
    }
}

#[utoipa::path(get, path = "/v1/me", tag = "auth", security(("bearer" = [])),
    responses(
        (status = 200, description = "Who the token is", body = Me),
        (status = 401, description = "No valid token", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 429, description = "Rate limited", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 503, description = "The store is away", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn me(State(state): State<ApiState>, caller: Caller) -> Response {
    let me = match (&caller.token, state.auth) {
        (Some(t), _) => Me { auth: "token".into(), name: Some(t.name.clone()), admin: t.admin },
        (None, AuthMode::Open | AuthMode::Tokens) => {
            Me { auth: "open".into(), name: None, admin: true }
        }
    };
    json_response(StatusCode::OK, &me)
}

#[utoipa::path(get, path = "/v1/tasks/builtin", tag = "tasks",
    responses((status = 200, description = "The nine benchmark tasks", body = BuiltinTasks)))]
pub async fn builtin_tasks() -> Response {
    let tasks = tasks::task::BUILTIN
        .iter()
        .map(|name| BuiltinTask {
            name: name.to_string(),
            goal: tasks::TaskSpec::builtin(name).map(|t| t.goal).unwrap_or_default(),
        })
        .collect();
    json_response(StatusCode::OK, &BuiltinTasks { tasks })
}

/// A request body must be said to be JSON: `application/json`, or a `+json` type, with
/// any parameters (`; charset=utf-8`). Anything else is 415, before the body is read.
fn json_content_type(headers: &HeaderMap) -> Result<(), Problem> {
    let refused = |got: &str| {
        let mut p = Problem::invalid(
            "Content-Type",
            format!("must be application/json for a request body, got {got}"),
        );
        p.status = StatusCode::UNSUPPORTED_MEDIA_TYPE.as_u16();
        p
    };
    let Some(value) = headers.get(header::CONTENT_TYPE) else {
        return Err(refused("none"));
    };
    let text = value.to_str().map_err(|_| refused("a value that is not ASCII"))?;
    let essence = text.split(';').next().unwrap_or("").trim().to_ascii_lowercase();
    let json = essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"));
    if json { Ok(()) } else { Err(refused(&format!("'{text}'"))) }
}

/// A submission's body, checked: the task, its document and the options.
fn submission(body: &[u8]) -> Result<(tasks::TaskSpec, Value, JobOptions), Problem> {
    let value: Value = serde_json::from_slice(body)
        .map_err(|e| Problem::invalid("body", format!("is not JSON: {e}")))?;
    let Value::Object(mut fields) = value else {
        return Err(Problem::invalid("body", "must be an object with 'task' and 'options'"));
    };
    if let Some(other) = fields.keys().find(|k| !matches!(k.as_str(), "task" | "options")) {
        return Err(Problem::invalid(other, "unknown field; expected 'task' or 'options'"));
    }
    let task = match fields.remove("task") {
        Some(Value::String(name)) => {
            tasks::TaskSpec::builtin(&name).map_err(|e| Problem::invalid("task", e.rule))?
        }
        Some(document @ Value::Object(_)) => {
            let task: tasks::TaskSpec =
                serde_path_to_error::deserialize(&document).map_err(|e| {
                    Problem::invalid(&subpath("task", &e.path().to_string()), e.inner())
                })?;
            task.validate().map_err(|e| Problem::invalid(&subpath("task", &e.path), e.rule))?;
            task
        }
        Some(_) => {
            return Err(Problem::invalid(
                "task",
                "must be a built-in task's name or a task document",
            ));
        }
        None => return Err(Problem::invalid("task", "is required")),
    };
    let options = match fields.remove("options") {
        None | Some(Value::Null) => JobOptions::default(),
        Some(o @ Value::Object(_)) => serde_path_to_error::deserialize(&o)
            .map_err(|e| Problem::invalid(&subpath("options", &e.path().to_string()), e.inner()))?,
        Some(_) => return Err(Problem::invalid("options", "must be an object")),
    };
    options.validate().map_err(|e| Problem::invalid(&format!("options.{}", e.field), e.rule))?;
    let spec = serde_json::to_value(&task)
        .map_err(|e| Problem::internal(ErrorCode::Internal, "serialising the task", e))?;
    Ok((task, spec, options))
}

/// `task` + `.scene.objects[0]`, without serde's `.` for the root.
fn subpath(root: &str, path: &str) -> String {
    match path {
        "" | "." => root.to_string(),
        p if p.starts_with('[') => format!("{root}{p}"),
        p => format!("{root}.{p}"),
    }
}

#[utoipa::path(post, path = "/v1/tasks", tag = "tasks", security(("bearer" = [])),
    request_body = SubmitBody,
    params(("Idempotency-Key" = Option<String>, Header, description = "A second submission with the same key (and body) returns the first job")),
    responses(
        (status = 201, description = "A job was made", body = Submitted),
        (status = 200, description = "The key was used before: the first job", body = Submitted),
        (status = 400, description = "A rule is broken; `field` names where", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 401, description = "No valid token", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 409, description = "The key was used for another submission", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 413, description = "The body is over 1 MiB", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 415, description = "The body is not said to be JSON (`Content-Type: application/json`)", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 429, description = "Rate limited", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 503, description = "The store is away", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn submit(
    State(state): State<ApiState>,
    caller: Caller,
    headers: HeaderMap,
    body: Body,
) -> Result<Response, Problem> {
    json_content_type(&headers)?;
    let body: Bytes = axum::body::to_bytes(body, MAX_BODY).await.map_err(|_| {
        Problem::new(ErrorCode::TooLarge, format!("body: must be at most {MAX_BODY} bytes"))
            .with_field("body")
    })?;
    let key = match headers.get("idempotency-key") {
        None => None,
        Some(v) => {
            let k = v.to_str().ok().filter(|k| !k.is_empty() && k.len() <= MAX_KEY).ok_or_else(
                || {
                    Problem::invalid(
                        "Idempotency-Key",
                        format!("must be 1 to {MAX_KEY} visible ASCII characters"),
                    )
                },
            )?;
            Some(k.to_string())
        }
    };
    let (task, spec, options) = submission(&body)?;
    let options = serde_json::to_value(&options)
        .map_err(|e| Problem::internal(ErrorCode::Internal, "serialising", e))?;
    // Keys are the caller's own: one token's key never finds another's job.
    let scoped = key.as_ref().map(|k| match caller.id() {
        Some(id) => format!("api:t{id}:{k}"),
        None => format!("api:open:{k}"),
    });
    let made = state
        .store
        .submit(&task.name, &spec, &options, scoped.as_deref(), caller.id())
        .await
        .map_err(Problem::store)?;
    if !made.created {
        let same_task = state.store.job_task(made.job_id).await.map_err(Problem::store)?;
        let record = state.store.job_record(made.job_id).await.map_err(Problem::store)?;
        if same_task.as_ref() != Some(&spec) || record.map(|r| r.options) != Some(options) {
            return Err(Problem::new(
                ErrorCode::Conflict,
                format!(
                    "Idempotency-Key: used before for another submission (job {})",
                    made.job_id
                ),
            )
            .with_field("Idempotency-Key"));
        }
    }
    tracing::info!(job = made.job_id, task = %task.name, created = made.created, "submitted over REST");
    let url = format!("/v1/jobs/{}", made.job_id);
    let status = if made.created { StatusCode::CREATED } else { StatusCode::OK };
    let mut response = json_response(
        status,
        &Submitted { job_id: made.job_id, created: made.created, url: url.clone() },
    );
    if let Ok(v) = HeaderValue::from_str(&url) {
        response.headers_mut().insert(header::LOCATION, v);
    }
    Ok(response)
}

#[utoipa::path(get, path = "/v1/jobs", tag = "jobs", security(("bearer" = [])),
    params(
        ("limit" = Option<i64>, Query, minimum = 1, maximum = 100, description = "Jobs a page, 1 to 100 (20)"),
        ("before" = Option<i64>, Query, minimum = 1, description = "Only jobs with a smaller id (the next page)"),
    ),
    responses(
        (status = 200, description = "The caller's jobs (an admin's: all), newest first", body = JobPage),
        (status = 400, description = "Bad pagination", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 401, description = "No valid token", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 429, description = "Rate limited", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 503, description = "The store is away", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn list_jobs(
    State(state): State<ApiState>,
    caller: Caller,
    RawQuery(query): RawQuery,
    headers: HeaderMap,
) -> Result<Response, Problem> {
    let params = query_params(&query);
    let limit = int_param(&params, "limit", 1..=MAX_PAGE as i64)?.unwrap_or(PAGE as i64) as u32;
    let before = int_param(&params, "before", 1..=i64::MAX)?;
    let owner = if caller.admin() { None } else { caller.id() };
    let rows = state.store.jobs(JobQuery { owner, before, limit }).await.map_err(Problem::store)?;
    let next = (rows.len() == limit as usize)
        .then(|| rows.last().map(|r| format!("/v1/jobs?limit={limit}&before={}", r.job_id)))
        .flatten();
    let mut jobs = Vec::with_capacity(rows.len());
    for row in rows {
        jobs.push(view(&state, row).await?);
    }
    Ok(tagged(&headers, &JobPage { jobs, next }))
}

#[utoipa::path(get, path = "/v1/jobs/{id}", tag = "jobs", security(("bearer" = [])),
    params(("id" = i64, Path, minimum = 1, description = "The job's id")),
    responses(
        (status = 200, description = "The job: state, stage, progress, best so far", body = JobView),
        (status = 304, description = "Unchanged since the ETag in If-None-Match"),
        (status = 400, description = "Not a job id", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 401, description = "No valid token", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 404, description = "No such job (or not the caller's)", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 429, description = "Rate limited", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 503, description = "The store is away", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn get_job(
    State(state): State<ApiState>,
    caller: Caller,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Response, Problem> {
    let id = job_id(&id)?;
    let missing = || Problem::not_found(format!("job {id} does not exist"));
    let cached = state.views.get(id);
    if let Some(c) = &cached
        && c.checked.elapsed() < FRESH_FOR
    {
        return if caller.sees(c.owner) { Ok(c.tagged.reply(&headers)) } else { Err(missing()) };
    }
    let checked = std::time::Instant::now();
    let (version, owner) =
        state.store.job_version(id).await.map_err(Problem::store)?.ok_or_else(missing)?;
    if !caller.sees(owner) {
        return Err(missing());
    }
    let tagged = match cached.filter(|c| c.version == version) {
        Some(c) => c.tagged,
        None => {
            let record =
                state.store.job_record(id).await.map_err(Problem::store)?.ok_or_else(missing)?;
            Tagged::of(&view(&state, record).await?)?
        }
    };
    // Kept under the version read first: a change since then only makes it rebuild again.
    state.views.put(id, CachedView { version, owner, tagged: tagged.clone(), checked });
    Ok(tagged.reply(&headers))
}

#[utoipa::path(get, path = "/v1/jobs/{id}/generations", tag = "jobs", security(("bearer" = [])),
    params(("id" = i64, Path, minimum = 1, description = "The job's id")),
    responses(
        (status = 200, description = "Each generation's best, mean and worst score", body = Generations),
        (status = 304, description = "Unchanged since the ETag in If-None-Match"),
        (status = 400, description = "Not a job id", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 401, description = "No valid token", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 404, description = "No such job (or not the caller's)", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 429, description = "Rate limited", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 503, description = "The store is away", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn generations(
    State(state): State<ApiState>,
    caller: Caller,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Response, Problem> {
    let record = owned(&state, &caller, &id).await?;
    let rows = state.store.generation_scores(record.job_id).await.map_err(Problem::store)?;
    let generations = rows
        .into_iter()
        .map(|g| GenerationView { index: g.index, best: g.best, mean: g.mean, worst: g.worst })
        .collect();
    Ok(tagged(&headers, &Generations { generations }))
}

#[utoipa::path(get, path = "/v1/jobs/{id}/candidates", tag = "jobs", security(("bearer" = [])),
    params(
        ("id" = i64, Path, minimum = 1, description = "The job's id"),
        ("generation" = i64, Query, minimum = 0, maximum = 4294967295_i64, description = "The generation, from 0"),
    ),
    responses(
        (status = 200, description = "The generation's candidates: parameters, score, worker, seconds", body = Candidates),
        (status = 400, description = "Not a job id, or no generation given", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 401, description = "No valid token", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 404, description = "No such job or generation", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 429, description = "Rate limited", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 503, description = "The store is away", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn candidates(
    State(state): State<ApiState>,
    caller: Caller,
    Path(id): Path<String>,
    RawQuery(query): RawQuery,
) -> Result<Response, Problem> {
    let record = owned(&state, &caller, &id).await?;
    let params = query_params(&query);
    let generation = int_param(&params, "generation", 0..=u32::MAX as i64)?.ok_or_else(|| {
        Problem::invalid("generation", "is required (a generation's index, from 0)")
    })? as u32;
    let rows = state.store.candidates(record.job_id, generation).await.map_err(Problem::store)?;
    if rows.is_empty() {
        return Err(Problem::not_found(format!(
            "job {}: generation {generation} is not recorded",
            record.job_id
        )));
    }
    let candidates = rows
        .into_iter()
        .map(|c| CandidateView {
            index: c.index,
            parameters: c.parameters,
            score: c.score,
            status: c.status,
            reason: c.reason,
            worker: c.worker,
            seconds: c.seconds,
        })
        .collect();
    Ok(json_response(StatusCode::OK, &Candidates { generation, candidates }))
}

#[utoipa::path(get, path = "/v1/jobs/{id}/design", tag = "jobs", security(("bearer" = [])),
    params(("id" = i64, Path, minimum = 1, description = "The job's id")),
    responses(
        (status = 200, description = "The designer's proposal, the starting candidate and its note", body = Object),
        (status = 400, description = "Not a job id", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 401, description = "No valid token", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 404, description = "No such job, or not designed yet", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 429, description = "Rate limited", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 503, description = "The store is away", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn design(
    State(state): State<ApiState>,
    caller: Caller,
    Path(id): Path<String>,
) -> Result<Response, Problem> {
    let record = owned(&state, &caller, &id).await?;
    let design =
        state.store.design(record.job_id).await.map_err(Problem::store)?.ok_or_else(|| {
            Problem::not_found(format!(
                "job {}: not designed yet (stage {})",
                record.job_id, record.stage
            ))
        })?;
    Ok(json_response(StatusCode::OK, &design))
}

#[utoipa::path(get, path = "/v1/jobs/{id}/artifacts", tag = "artifacts", security(("bearer" = [])),
    params(("id" = i64, Path, minimum = 1, description = "The job's id")),
    responses(
        (status = 200, description = "The job's artifacts with their URLs", body = Artifacts),
        (status = 304, description = "Unchanged since the ETag in If-None-Match"),
        (status = 400, description = "Not a job id", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 401, description = "No valid token", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 404, description = "No such job (or not the caller's)", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 429, description = "Rate limited", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 503, description = "The store is away", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn artifacts(
    State(state): State<ApiState>,
    caller: Caller,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Response, Problem> {
    let record = owned(&state, &caller, &id).await?;
    let rows = state.store.artifacts(record.job_id).await.map_err(Problem::store)?;
    let artifacts = rows
        .into_iter()
        .map(|(name, media_type, _, bytes)| ArtifactView {
            url: format!("/v1/jobs/{}/artifacts/{name}", record.job_id),
            name,
            media_type,
            bytes,
        })
        .collect();
    Ok(tagged(&headers, &Artifacts { artifacts }))
}

#[utoipa::path(get, path = "/v1/jobs/{id}/artifacts/{name}", tag = "artifacts", security(("bearer" = [])),
    params(
        ("id" = i64, Path, minimum = 1, description = "The job's id"),
        ("name" = String, Path, description = "The artifact's name (may hold slashes: renders/iso.png)"),
    ),
    responses(
        (status = 200, description = "The artifact's bytes, as its media type", content_type = "application/octet-stream"),
        (status = 400, description = "Not a job id", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 401, description = "No valid token", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 404, description = "No such job or artifact", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 429, description = "Rate limited", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 503, description = "The store or the artifact store is away", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn artifact(
    State(state): State<ApiState>,
    caller: Caller,
    Path((id, name)): Path<(String, String)>,
) -> Result<Response, Problem> {
    let record = owned(&state, &caller, &id).await?;
    let rows = state.store.artifacts(record.job_id).await.map_err(Problem::store)?;
    let Some((_, media_type, location, _)) = rows.into_iter().find(|a| a.0 == name) else {
        return Err(Problem::not_found(format!("job {}: no artifact '{name}'", record.job_id)));
    };
    let artifacts = state.artifacts.clone();
    let bytes = tokio::task::spawn_blocking(move || artifacts.get(&location))
        .await
        .map_err(|e| Problem::internal(ErrorCode::Internal, "reading an artifact", e))?
        .map_err(|e| Problem::internal(ErrorCode::Unavailable, &format!("artifact '{name}'"), e))?;
    let file = name.rsplit('/').next().unwrap_or(&name).replace('"', "");
    let inline = media_type.starts_with("image/") || media_type == "application/json";
    let disposition = if inline {
        format!("inline; filename=\"{file}\"")
    } else {
        format!("attachment; filename=\"{file}\"")
    };
    let mut response = (StatusCode::OK, bytes).into_response();
    let h = response.headers_mut();
    if let Ok(v) = HeaderValue::from_str(&media_type) {
        h.insert(header::CONTENT_TYPE, v);
    }
    if let Ok(v) = HeaderValue::from_str(&disposition) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("private, max-age=60"));
    Ok(response)
}

#[utoipa::path(post, path = "/v1/jobs/{id}/cancel", tag = "jobs", security(("bearer" = [])),
    params(("id" = i64, Path, minimum = 1, description = "The job's id")),
    responses(
        (status = 202, description = "Canceled: queued work is withdrawn and the orchestrator stops", body = JobView),
        (status = 400, description = "Not a job id", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 401, description = "No valid token", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 404, description = "No such job (or not the caller's)", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 409, description = "The job had already ended", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 429, description = "Rate limited", body = ProblemDocument, content_type = "application/problem+json"),
        (status = 503, description = "The store is away", body = ProblemDocument, content_type = "application/problem+json"),
    ))]
pub async fn cancel(
    State(state): State<ApiState>,
    caller: Caller,
    Path(id): Path<String>,
) -> Result<Response, Problem> {
    let record = owned(&state, &caller, &id).await?;
    let id = record.job_id;
    match state.store.cancel_job(id).await.map_err(Problem::store)? {
        Some(Cancel::Canceled) => {
            tracing::info!(job = id, "canceled over REST");
            let record = state
                .store
                .job_record(id)
                .await
                .map_err(Problem::store)?
                .ok_or_else(|| Problem::not_found(format!("job {id} does not exist")))?;
            Ok(json_response(StatusCode::ACCEPTED, &view(&state, record).await?))
        }
        Some(Cancel::Ended(s)) => {
            Err(Problem::new(ErrorCode::Conflict, format!("job {id} has already ended ({s})")))
        }
        None => Err(Problem::not_found(format!("job {id} does not exist"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_are_joined_under_their_root() {
        assert_eq!(subpath("task", "."), "task");
        assert_eq!(subpath("task", "scene.objects[0]"), "task.scene.objects[0]");
        assert_eq!(subpath("options", "population"), "options.population");
    }
}
