//! A client for the OpenAI-compatible chat API (`POST {base}/chat/completions`): text and
//! PNG images, structured output, retries, token usage and cost, and a transcript.
//!
//! One client speaks to OpenAI, vLLM, Ollama and llama.cpp's server. Where they differ it
//! adapts from the server's own answer rather than from a table of vendors:
//! - a 400 naming `max_tokens` (OpenAI's reasoning models want `max_completion_tokens`),
//!   `temperature` (some accept only the default) or `response_format` / `json_schema`
//!   (servers without strict structured output) makes it resend without that field, or with
//!   `json_object` mode and the schema in the prompt; the change is kept for later calls;
//! - `Retry-After` is read as seconds or an HTTP date, and `retry-after-ms` too;
//! - a reply with no `usage` (some servers omit it) is charged at an estimate of four
//!   characters a token, and says so;
//! - JSON wrapped in a Markdown fence or preceded by a sentence (local models in
//!   `json_object` mode) is unwrapped before parsing;
//! - no `Authorization` header is sent without a key (Ollama and llama.cpp need none).
//!
//! `finish_reason: length` is a failure ([`ChatError::CutOff`]): a cut-off design is never
//! parsed as if it were whole. 429 and 5xx replies, timeouts and refused connections are
//! retried with exponential backoff and full jitter, honouring the server's Retry-After;
//! OpenAI's `insufficient_quota` 429 is not retried, since waiting does not mend it.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

use base64::Engine;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use crate::transcript::{Budget, Transcript};

/// How the model is asked for JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Structured {
    /// `response_format: json_schema` with `strict: true`, falling back to `json_object`
    /// when the server refuses it.
    #[default]
    JsonSchema,
    /// `response_format: json_object`, the schema in the prompt, validated here.
    JsonObject,
}

/// Dollars per million tokens.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Price {
    pub input: f64,
    pub output: f64,
}

/// One model endpoint and how to talk to it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChatConfig {
    /// Up to and including the API version, e.g. `https://api.openai.com/v1`,
    /// `http://localhost:11434/v1` (Ollama), `http://localhost:8000/v1` (vLLM).
    pub base_url: String,
    #[serde(default, skip_serializing)]
    pub api_key: Option<String>,
    pub model: String,
    #[serde(default)]
    pub temperature: Option<f64>,
    /// The most tokens a reply may have.
    #[serde(default = "default_max_tokens")]
    pub max_tokens: u32,
    /// Per request, from connecting to the last byte of the reply.
    #[serde(default = "default_timeout", with = "seconds")]
    pub timeout: Duration,
    /// Attempts after the first on 429, 5xx, timeouts and connection failures.
    #[serde(default = "default_retries")]
    pub retries: u32,
    /// The first wait before a retry; each later one doubles, up to `max_backoff`.
    #[serde(default = "default_backoff", with = "seconds")]
    pub backoff: Duration,
    #[serde(default = "default_max_backoff", with = "seconds")]
    pub max_backoff: Duration,
    /// The longest Retry-After honoured; a server asking for more is an error.
    #[serde(default = "default_max_retry_after", with = "seconds")]
    pub max_retry_after: Duration,
    #[serde(default)]
    pub structured: Structured,
    /// What a token costs, for the job's budget; zero for a local server.
    #[serde(default)]
    pub price: Price,
}

fn default_max_tokens() -> u32 {
    8192
}
fn default_timeout() -> Duration {
    Duration::from_secs(120)
}
fn default_retries() -> u32 {
    4
}
fn default_backoff() -> Duration {
    Duration::from_secs(1)
}
fn default_max_backoff() -> Duration {
    Duration::from_secs(30)
}
fn default_max_retry_after() -> Duration {
    Duration::from_secs(120)
}

mod seconds {
    use std::time::Duration;

    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(d.as_secs_f64())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Duration, D::Error> {
        let v = f64::deserialize(d)?;
        Duration::try_from_secs_f64(v)
            .map_err(|_| serde::de::Error::custom(format!("{v} is not a duration in seconds")))
    }
}

impl ChatConfig {
    /// A config with the defaults for everything but where and which model.
    pub fn new(base_url: impl Into<String>, model: impl Into<String>) -> ChatConfig {
        ChatConfig {
            base_url: base_url.into(),
            api_key: None,
            model: model.into(),
            temperature: None,
            max_tokens: default_max_tokens(),
            timeout: default_timeout(),
            retries: default_retries(),
            backoff: default_backoff(),
            max_backoff: default_max_backoff(),
            max_retry_after: default_max_retry_after(),
            structured: Structured::default(),
            price: Price::default(),
        }
    }

    /// The endpoint URL.
    pub fn url(&self) -> String {
        format!("{}/chat/completions", self.base_url.trim_end_matches('/'))
    }
}

/// One piece of a message.
#[derive(Debug, Clone, PartialEq)]
pub enum Content {
    Text(String),
    /// A PNG picture, sent as a base64 data URL.
    Png {
        name: String,
        bytes: Vec<u8>,
    },
}

/// Who speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    System,
    User,
    Assistant,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub role: Role,
    pub content: Vec<Content>,
}

impl Message {
    pub fn system(text: impl Into<String>) -> Message {
        Message { role: Role::System, content: vec![Content::Text(text.into())] }
    }
    pub fn user(text: impl Into<String>) -> Message {
        Message { role: Role::User, content: vec![Content::Text(text.into())] }
    }
    pub fn assistant(text: impl Into<String>) -> Message {
        Message { role: Role::Assistant, content: vec![Content::Text(text.into())] }
    }

    fn wire(&self) -> Value {
        let images = self.content.iter().any(|c| matches!(c, Content::Png { .. }));
        // Plain text goes as a string: some servers (older llama.cpp, Ollama for text
        // models) take content arrays only for vision models.
        if !images {
            let text: Vec<&str> = self
                .content
                .iter()
                .filter_map(|c| if let Content::Text(t) = c { Some(t.as_str()) } else { None })
                .collect();
            return json!({ "role": self.role, "content": text.join("\n\n") });
        }
        let parts: Vec<Value> = self
            .content
            .iter()
            .map(|c| match c {
                Content::Text(t) => json!({ "type": "text", "text": t }),
                Content::Png { bytes, .. } => json!({
                    "type": "image_url",
                    "image_url": { "url": png_data_url(bytes) },
                }),
            })
            .collect();
        json!({ "role": self.role, "content": parts })
    }
}

/// `data:image/png;base64,...`.
pub fn png_data_url(bytes: &[u8]) -> String {
    format!("data:image/png;base64,{}", base64::engine::general_purpose::STANDARD.encode(bytes))
}

/// The JSON a reply must match: a name and a JSON Schema.
#[derive(Debug, Clone, PartialEq)]
pub struct Schema {
    pub name: String,
    pub schema: Value,
}

/// Tokens one call used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Usage {
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
    /// The server reported no usage; these are estimates from the text's length.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub estimated: bool,
}

impl Usage {
    pub fn cost(&self, price: &Price) -> f64 {
        (self.prompt_tokens as f64 * price.input + self.completion_tokens as f64 * price.output)
            / 1e6
    }
}

/// A model's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct Reply {
    pub content: String,
    pub usage: Usage,
    pub cost: f64,
    /// Requests it took, retries included.
    pub attempts: u32,
}

/// Why a call gave no usable answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChatError {
    #[error("{url}: {reason}")]
    Config { url: String, reason: String },
    #[error("the job's model budget is spent: {0}")]
    BudgetSpent(String),
    #[error("the reply was cut off by the token limit ({max_tokens} tokens, finish_reason length)")]
    CutOff { max_tokens: u32, partial: String },
    #[error("the model refused: {0}")]
    Refused(String),
    #[error("the server rejected the request (HTTP {status}): {message}")]
    Rejected { status: u16, message: String },
    #[error("the server refused the API key (HTTP {status}): {message}")]
    Auth { status: u16, message: String },
    #[error("gave up after {attempts} attempts: {last}")]
    GaveUp { attempts: u32, last: String },
    #[error("the server's reply is not a chat completion: {0}")]
    Protocol(String),
    #[error("the reply is not JSON ({error}); it began: {start}")]
    InvalidJson { error: String, start: String },
}

/// What was learnt about the server from its refusals.
#[derive(Debug, Clone, Copy, Default)]
struct Quirks {
    max_completion_tokens: bool,
    no_temperature: bool,
    json_object: bool,
}

/// A client for one role's model, shared by the agents of one job.
#[derive(Debug, Clone)]
pub struct ChatClient {
    pub config: ChatConfig,
    /// The role it plays, as named in the transcript (proposer, critic, tool_user).
    pub role: String,
    http: reqwest::blocking::Client,
    quirks: Arc<Mutex<Quirks>>,
    transcript: Transcript,
    budget: Budget,
}

/// How one attempt ended.
enum Attempt {
    Done(Reply),
    /// Worth trying again after the wait (the server's, or the backoff's when `None`).
    Again {
        reason: String,
        wait: Option<Duration>,
    },
    /// The server refused a field; resend at once without it.
    Adapted,
    Fail(ChatError),
}

impl ChatClient {
    pub fn new(
        config: ChatConfig,
        role: impl Into<String>,
        transcript: Transcript,
        budget: Budget,
    ) -> Result<ChatClient, ChatError> {
        let url = config.url();
        let parsed = reqwest::Url::parse(&url).map_err(|e| ChatError::Config {
            url: url.clone(),
            reason: format!("base_url: {e}"),
        })?;
        if !matches!(parsed.scheme(), "http" | "https") {
            return Err(ChatError::Config {
                url,
                reason: "base_url: must be http or https".into(),
            });
        }
        if config.model.trim().is_empty() {
            return Err(ChatError::Config { url, reason: "model: must not be empty".into() });
        }
        let http = reqwest::blocking::Client::builder()
            .timeout(config.timeout)
            .connect_timeout(config.timeout.min(Duration::from_secs(10)))
            .build()
            .map_err(|e| ChatError::Config { url, reason: e.to_string() })?;
        let quirks = Quirks {
            json_object: config.structured == Structured::JsonObject,
            ..Quirks::default()
        };
        Ok(ChatClient {
            config,
            role: role.into(),
            http,
            quirks: Arc::new(Mutex::new(quirks)),
            transcript,
            budget,
        })
    }

    fn quirks(&self) -> Quirks {
        *self.quirks.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Whether this client has fallen back to `json_object` mode (asked or learnt).
    pub fn uses_json_object(&self) -> bool {
        self.quirks().json_object
    }

    /// The request body for `messages`.
    fn body(&self, messages: &[Message], schema: Option<&Schema>) -> Value {
        let q = self.quirks();
        let mut wire: Vec<Value> = messages.iter().map(Message::wire).collect();
        let mut body = json!({ "model": self.config.model, "stream": false });
        if let Some(s) = schema {
            if q.json_object {
                // The schema goes in the prompt, as the last system word before the talk.
                let note = format!(
                    "Answer with one JSON object only, no prose and no Markdown fence. It must \
                     match this JSON Schema (named {}):\n{}",
                    s.name, s.schema
                );
                wire.insert(
                    messages.iter().take_while(|m| m.role == Role::System).count(),
                    json!({ "role": "system", "content": note }),
                );
                body["response_format"] = json!({ "type": "json_object" });
            } else {
                body["response_format"] = json!({
                    "type": "json_schema",
                    "json_schema": { "name": s.name, "schema": s.schema, "strict": true },
                });
            }
        }
        body["messages"] = Value::Array(wire);
        if q.max_completion_tokens {
            body["max_completion_tokens"] = json!(self.config.max_tokens);
        } else {
            body["max_tokens"] = json!(self.config.max_tokens);
        }
        if let (Some(t), false) = (self.config.temperature, q.no_temperature) {
            body["temperature"] = json!(t);
        }
        body
    }

    /// Send `messages` and return the model's text.
    pub fn complete(
        &self,
        messages: &[Message],
        schema: Option<&Schema>,
    ) -> Result<Reply, ChatError> {
        self.budget.check()?;
        let started = Instant::now();
        let mut attempts = 0u32;
        let mut adaptations = 0u32;
        loop {
            attempts += 1;
            let body = self.body(messages, schema);
            match self.attempt(&body, attempts) {
                Attempt::Done(mut reply) => {
                    reply.attempts = attempts;
                    self.budget.charge(&reply.usage, reply.cost);
                    self.transcript.note(
                        &self.role,
                        "usage",
                        json!({
                            "usage": reply.usage,
                            "cost_usd": reply.cost,
                            "attempts": attempts,
                            "seconds": started.elapsed().as_secs_f64(),
                            "spent": self.budget.spent(),
                        }),
                    );
                    return Ok(reply);
                }
                Attempt::Adapted if adaptations < 3 => {
                    adaptations += 1;
                    attempts -= 1;
                }
                Attempt::Adapted => {
                    return Err(ChatError::Rejected {
                        status: 400,
                        message: "the server kept refusing after the client adapted".into(),
                    });
                }
                Attempt::Fail(e) => {
                    self.transcript.error(&self.role, attempts, &e.to_string());
                    return Err(e);
                }
                Attempt::Again { reason, wait } => {
                    if attempts > self.config.retries {
                        let e = ChatError::GaveUp { attempts, last: reason };
                        self.transcript.error(&self.role, attempts, &e.to_string());
                        return Err(e);
                    }
                    let wait = match wait {
                        Some(w) if w > self.config.max_retry_after => {
                            let e = ChatError::GaveUp {
                                attempts,
                                last: format!(
                                    "{reason}; the server asks to wait {:.0} s, more than the \
                                     {:.0} s allowed (max_retry_after)",
                                    w.as_secs_f64(),
                                    self.config.max_retry_after.as_secs_f64()
                                ),
                            };
                            self.transcript.error(&self.role, attempts, &e.to_string());
                            return Err(e);
                        }
                        Some(w) => w,
                        None => self.backoff(attempts),
                    };
                    self.transcript.retry(&self.role, attempts, &reason, wait, started.elapsed());
                    std::thread::sleep(wait);
                }
            }
        }
    }

    /// Full jitter: a uniform wait in [0, min(max, base * 2^(n-1))].
    fn backoff(&self, attempt: u32) -> Duration {
        let cap = self
            .config
            .backoff
            .saturating_mul(1u32 << (attempt - 1).min(16))
            .min(self.config.max_backoff);
        cap.mul_f64(jitter())
    }

    fn attempt(&self, body: &Value, attempt: u32) -> Attempt {
        self.transcript.request(&self.role, attempt, body);
        let mut request = self.http.post(self.config.url()).json(body);
        if let Some(key) = self.config.api_key.as_deref().filter(|k| !k.is_empty()) {
            request = request.bearer_auth(key);
        }
        let response = match request.send() {
            Ok(r) => r,
            Err(e) if e.is_timeout() => {
                return Attempt::Again {
                    reason: format!("no reply within {:.1} s", self.config.timeout.as_secs_f64()),
                    wait: None,
                };
            }
            Err(e) => return Attempt::Again { reason: format!("request failed: {e}"), wait: None },
        };
        let status = response.status().as_u16();
        let wait = retry_after(response.headers());
        let text = match response.text() {
            Ok(t) => t,
            Err(e) if e.is_timeout() => {
                return Attempt::Again {
                    reason: format!(
                        "the reply did not finish within {:.1} s",
                        self.config.timeout.as_secs_f64()
                    ),
                    wait: None,
                };
            }
            Err(e) => {
                return Attempt::Again { reason: format!("reading the reply: {e}"), wait: None };
            }
        };
        self.transcript.reply(&self.role, attempt, status, &text);
        let message = error_message(&text);
        match status {
            200..=299 => self.parse(&text),
            429 if message.contains("insufficient_quota") => {
                Attempt::Fail(ChatError::Rejected { status, message })
            }
            408 | 409 | 429 | 500..=599 => {
                Attempt::Again { reason: format!("HTTP {status}: {message}"), wait }
            }
            401 | 403 => Attempt::Fail(ChatError::Auth { status, message }),
            400 | 422 => {
                if self.adapt(&message) {
                    Attempt::Adapted
                } else {
                    Attempt::Fail(ChatError::Rejected { status, message })
                }
            }
            _ => Attempt::Fail(ChatError::Rejected { status, message }),
        }
    }

    /// Learn from a 400 what the server does not take; whether anything changed.
    fn adapt(&self, message: &str) -> bool {
        let m = message.to_ascii_lowercase();
        let mut q = self.quirks.lock().unwrap_or_else(|p| p.into_inner());
        if m.contains("max_tokens") && !q.max_completion_tokens {
            q.max_completion_tokens = true;
            return true;
        }
        if m.contains("temperature") && !q.no_temperature && self.config.temperature.is_some() {
            q.no_temperature = true;
            return true;
        }
        if (m.contains("response_format") || m.contains("json_schema") || m.contains("schema"))
            && !q.json_object
        {
            q.json_object = true;
            return true;
        }
        false
    }

    fn parse(&self, text: &str) -> Attempt {
        let v: Value = match serde_json::from_str(text) {
            Ok(v) => v,
            Err(e) => return Attempt::Fail(ChatError::Protocol(format!("not JSON: {e}"))),
        };
        let Some(choice) = v.get("choices").and_then(|c| c.get(0)) else {
            return Attempt::Fail(ChatError::Protocol("no choices[0]".into()));
        };
        let message = &choice["message"];
        let content = message["content"].as_str().unwrap_or_default().to_string();
        if let Some(refusal) = message["refusal"].as_str().filter(|r| !r.is_empty()) {
            return Attempt::Fail(ChatError::Refused(refusal.into()));
        }
        let usage = match v.get("usage").filter(|u| u.is_object()) {
            Some(u) => Usage {
                prompt_tokens: u["prompt_tokens"].as_u64().unwrap_or(0),
                completion_tokens: u["completion_tokens"].as_u64().unwrap_or(0),
                estimated: false,
            },
            None => Usage {
                prompt_tokens: 0,
                completion_tokens: content.len().div_ceil(4) as u64,
                estimated: true,
            },
        };
        let cost = usage.cost(&self.config.price);
        if choice["finish_reason"].as_str() == Some("length") {
            self.budget.charge(&usage, cost);
            return Attempt::Fail(ChatError::CutOff {
                max_tokens: self.config.max_tokens,
                partial: content,
            });
        }
        if content.trim().is_empty() {
            return Attempt::Fail(ChatError::Protocol("the reply's message has no content".into()));
        }
        Attempt::Done(Reply { content, usage, cost, attempts: 0 })
    }

    /// Send `messages` asking for JSON that matches `schema`; the reply parsed (not yet
    /// validated: that is the caller's, with its own rules).
    pub fn complete_json(
        &self,
        messages: &[Message],
        schema: &Schema,
    ) -> Result<(Value, Reply), ChatError> {
        let reply = self.complete(messages, Some(schema))?;
        let value = parse_json_reply(&reply.content)?;
        Ok((value, reply))
    }
}

/// A uniform number in [0, 1) from the process's hash seed and the clock: retry waits need
/// spread, not reproducibility.
fn jitter() -> f64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).unwrap_or_default().as_nanos(),
    );
    (h.finish() >> 11) as f64 / (1u64 << 53) as f64
}

/// The wait a 429 or 503 asks for: `retry-after-ms`, or `Retry-After` in seconds or as an
/// HTTP date.
fn retry_after(headers: &reqwest::header::HeaderMap) -> Option<Duration> {
    let get = |name: &str| headers.get(name).and_then(|v| v.to_str().ok()).map(str::trim);
    if let Some(ms) = get("retry-after-ms").and_then(|v| v.parse::<f64>().ok()) {
        return Duration::try_from_secs_f64(ms / 1000.0).ok();
    }
    let value = get("retry-after")?;
    if let Ok(s) = value.parse::<f64>() {
        return Duration::try_from_secs_f64(s).ok();
    }
    let when = httpdate::parse_http_date(value).ok()?;
    Some(when.duration_since(SystemTime::now()).unwrap_or_default())
}

/// The error's own words from an OpenAI-style error body (`{"error": {"message", "code"}}`),
/// or the body itself.
fn error_message(text: &str) -> String {
    let Ok(v) = serde_json::from_str::<Value>(text) else {
        return text.chars().take(500).collect();
    };
    let e = &v["error"];
    let msg = e["message"].as_str().or_else(|| e.as_str()).or_else(|| v["message"].as_str());
    let code = e["code"].as_str().or_else(|| e["type"].as_str());
    match (msg, code) {
        (Some(m), Some(c)) => format!("{m} ({c})"),
        (Some(m), None) => m.to_string(),
        _ => text.chars().take(500).collect(),
    }
}

/// The JSON object in a model's reply: the whole text, or what a Markdown fence holds, or
/// from the first `{` to the last `}`.
pub fn parse_json_reply(content: &str) -> Result<Value, ChatError> {
    let text = content.trim();
    let fenced = text
        .strip_prefix("```json")
        .or_else(|| text.strip_prefix("```"))
        .and_then(|t| t.trim_end().strip_suffix("```"))
        .map(str::trim);
    let braced = match (text.find('{'), text.rfind('}')) {
        (Some(a), Some(b)) if a < b => Some(&text[a..=b]),
        _ => None,
    };
    let mut first_error = None;
    for candidate in [Some(text), fenced, braced].into_iter().flatten() {
        match serde_json::from_str::<Value>(candidate) {
            Ok(v) if v.is_object() => return Ok(v),
            Ok(_) => {
                first_error.get_or_insert_with(|| "a JSON value but not an object".to_string());
            }
            Err(e) => {
                first_error.get_or_insert_with(|| e.to_string());
            }
        }
    }
    Err(ChatError::InvalidJson {
        error: first_error.unwrap_or_default(),
        start: text.chars().take(200).collect(),
    })
}
