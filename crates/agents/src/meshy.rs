//! Text-to-3D through Meshy's API (`/openapi/v2/text-to-3d`): create a preview task, keep
//! its id on disk before polling (so a retried job resumes the same task instead of paying
//! for a new one), poll with a growing interval up to a deadline, download the GLB (or the
//! OBJ), and hand back a mesh in RobotSmith's frame: Z up, its longest extent along X
//! (`rotate_to_align`); the tool builder then scales it to the part's box.
//!
//! 429s are told apart by Meshy's error `code`: `rate_limit_exceeded` waits for Retry-After;
//! `pending_task_limit_reached` and `concurrent_task_limit_reached` (too many tasks running)
//! back off and try again; 5xx and timeouts are retried the same way. A task that ends
//! FAILED, CANCELED or EXPIRED is an error with Meshy's message, and its stored id is
//! removed so that the next attempt starts afresh. A finished mesh is kept beside its id, so
//! a rerun does not download it again.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use geometry::Mesh;
use geometry::io::Format;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// Where Meshy is and how patiently to wait for it.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshyConfig {
    /// `https://api.meshy.ai` (the paths below it are Meshy's own).
    pub base_url: String,
    pub api_key: String,
    /// The first wait between polls; it grows by half each poll, up to `max_poll`.
    pub poll: Duration,
    pub max_poll: Duration,
    /// How long one call waits for a task before giving up (the task id stays stored).
    pub deadline: Duration,
    /// Per HTTP request.
    pub timeout: Duration,
    /// Attempts after the first on 429, 5xx and timeouts, per request.
    pub retries: u32,
    pub backoff: Duration,
    /// Faces asked of Meshy's remesher.
    pub target_polycount: u32,
}

impl MeshyConfig {
    pub fn new(api_key: impl Into<String>) -> MeshyConfig {
        MeshyConfig {
            base_url: "https://api.meshy.ai".into(),
            api_key: api_key.into(),
            poll: Duration::from_secs(5),
            max_poll: Duration::from_secs(30),
            deadline: Duration::from_secs(15 * 60),
            timeout: Duration::from_secs(60),
            retries: 5,
            backoff: Duration::from_secs(2),
            target_polycount: 10_000,
        }
    }

    /// From `MESHY_API_KEY` (and `MESHY_BASE_URL`); `None` without a key.
    pub fn from_env() -> Option<MeshyConfig> {
        let key = std::env::var("MESHY_API_KEY").ok().filter(|k| !k.trim().is_empty())?;
        let mut c = MeshyConfig::new(key);
        if let Ok(url) = std::env::var("MESHY_BASE_URL") {
            c.base_url = url;
        }
        Some(c)
    }
}

/// Why no mesh came back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshyError {
    #[error("Meshy refused the API key (HTTP {status}): {message}")]
    Auth { status: u16, message: String },
    #[error("Meshy needs more credits (HTTP 402): {0}")]
    NoCredits(String),
    #[error("Meshy rejected the request (HTTP {status}): {message}")]
    Rejected { status: u16, message: String },
    #[error("Meshy task {id} ended {status}: {message}")]
    TaskEnded { id: String, status: String, message: String },
    #[error(
        "Meshy task {id} was still {status} after {waited:.0} s; its id is kept in {stored}, \
         so the next attempt resumes it"
    )]
    Deadline { id: String, status: String, waited: f64, stored: String },
    #[error("gave up after {attempts} attempts: {last}")]
    GaveUp { attempts: u32, last: String },
    #[error("Meshy's reply is not what its API documents: {0}")]
    Protocol(String),
    #[error("the model file does not load: {0}")]
    Mesh(String),
    #[error("{0}")]
    Io(String),
}

/// The stored record of one prompt's task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Stored {
    prompt: String,
    task_id: String,
}

/// A Meshy client that keeps its task ids and meshes in `dir` (one job's folder, say).
#[derive(Debug)]
pub struct Meshy {
    pub config: MeshyConfig,
    dir: PathBuf,
    http: reqwest::blocking::Client,
    /// Prompt -> task id, for the caller's record.
    made: Mutex<Vec<(String, String)>>,
}

/// How one request ended.
enum Sent {
    Ok(Value),
    Again { reason: String, wait: Option<Duration> },
    Fail(MeshyError),
}

impl Meshy {
    pub fn new(config: MeshyConfig, dir: &Path) -> Result<Meshy, MeshyError> {
        std::fs::create_dir_all(dir)
            .map_err(|e| MeshyError::Io(format!("{}: {e}", dir.display())))?;
        let http = reqwest::blocking::Client::builder()
            .timeout(config.timeout)
            .build()
            .map_err(|e| MeshyError::Io(e.to_string()))?;
        Ok(Meshy { config, dir: dir.to_path_buf(), http, made: Mutex::new(Vec::new()) })
    }

    /// The task ids used so far, by prompt.
    pub fn tasks(&self) -> Vec<(String, String)> {
        self.made.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// A file-name key for a prompt: its words, and a hash so that long or similar prompts
    /// do not collide.
    fn key(prompt: &str) -> String {
        let slug: String = prompt
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '-' })
            .collect::<String>()
            .split('-')
            .filter(|w| !w.is_empty())
            .take(6)
            .collect::<Vec<_>>()
            .join("-");
        // FNV-1a, stable across runs and builds (std's hasher is not).
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in prompt.bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
        format!("{slug}-{h:016x}")
    }

    fn id_path(&self, prompt: &str) -> PathBuf {
        self.dir.join(format!("{}.task.json", Meshy::key(prompt)))
    }

    fn mesh_path(&self, prompt: &str) -> PathBuf {
        self.dir.join(format!("{}.glb", Meshy::key(prompt)))
    }

    /// The mesh for `prompt`, from the folder if it was made before, else from Meshy.
    pub fn generate(&self, prompt: &str) -> Result<Mesh, MeshyError> {
        let done = self.mesh_path(prompt);
        if done.is_file() {
            return load(&done);
        }
        let id_file = self.id_path(prompt);
        let id = match std::fs::read_to_string(&id_file)
            .ok()
            .and_then(|t| serde_json::from_str::<Stored>(&t).ok())
        {
            Some(s) if s.prompt == prompt => s.task_id,
            _ => {
                let id = self.create(prompt)?;
                let record =
                    serde_json::to_vec(&Stored { prompt: prompt.into(), task_id: id.clone() })
                        .map_err(|e| MeshyError::Io(e.to_string()))?;
                write_atomically(&id_file, &record)?;
                id
            }
        };
        self.made.lock().unwrap_or_else(|p| p.into_inner()).push((prompt.into(), id.clone()));
        let task = match self.wait(&id, &id_file) {
            Ok(t) => t,
            Err(e @ MeshyError::TaskEnded { .. }) => {
                // A dead task is not resumed: the next attempt starts a new one.
                let _ = std::fs::remove_file(&id_file);
                return Err(e);
            }
            Err(e) => return Err(e),
        };
        let urls = &task["model_urls"];
        let (url, format) = match (urls["glb"].as_str(), urls["obj"].as_str()) {
            (Some(u), _) if !u.is_empty() => (u.to_string(), Format::Glb),
            (_, Some(u)) if !u.is_empty() => (u.to_string(), Format::Obj),
            _ => {
                return Err(MeshyError::Protocol(format!(
                    "task {id} SUCCEEDED with no glb or obj in model_urls"
                )));
            }
        };
        let bytes = self.download(&url)?;
        let mut mesh =
            geometry::io::import(&bytes, format).map_err(|e| MeshyError::Mesh(e.to_string()))?;
        if format == Format::Obj {
            // Meshy's OBJ is Y-up like its GLB; the GLB importer turns that itself.
            mesh.vertices.iter_mut().for_each(|v| *v = geometry::io::y_up_to_z_up(*v));
        }
        let mesh = mesh.rotate_to_align();
        if format == Format::Glb {
            write_atomically(&done, &bytes)?;
        }
        Ok(mesh)
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.config.base_url.trim_end_matches('/'))
    }

    fn create(&self, prompt: &str) -> Result<String, MeshyError> {
        let prompt: String = prompt.chars().take(600).collect();
        let body = json!({
            "mode": "preview",
            "prompt": prompt,
            "should_remesh": true,
            "topology": "triangle",
            "target_polycount": self.config.target_polycount,
        });
        let v = self.send(|| self.http.post(self.url("/openapi/v2/text-to-3d")).json(&body))?;
        v["result"]
            .as_str()
            .filter(|id| !id.is_empty())
            .map(str::to_string)
            .ok_or_else(|| MeshyError::Protocol(format!("the create reply has no result id: {v}")))
    }

    fn wait(&self, id: &str, id_file: &Path) -> Result<Value, MeshyError> {
        let started = Instant::now();
        let mut interval = self.config.poll;
        loop {
            let v =
                self.send(|| self.http.get(self.url(&format!("/openapi/v2/text-to-3d/{id}"))))?;
            let status = v["status"].as_str().unwrap_or_default().to_string();
            match status.as_str() {
                "SUCCEEDED" => return Ok(v),
                "FAILED" | "CANCELED" | "EXPIRED" => {
                    let message = v["task_error"]["message"]
                        .as_str()
                        .filter(|m| !m.is_empty())
                        .unwrap_or("no message")
                        .to_string();
                    return Err(MeshyError::TaskEnded { id: id.into(), status, message });
                }
                "PENDING" | "IN_PROGRESS" => {}
                other => {
                    return Err(MeshyError::Protocol(format!("task {id} has status '{other}'")));
                }
            }
            let waited = started.elapsed();
            if waited + interval > self.config.deadline {
                return Err(MeshyError::Deadline {
                    id: id.into(),
                    status,
                    waited: waited.as_secs_f64(),
                    stored: id_file.display().to_string(),
                });
            }
            std::thread::sleep(interval);
            interval = interval.mul_f64(1.5).min(self.config.max_poll);
        }
    }

    fn download(&self, url: &str) -> Result<Vec<u8>, MeshyError> {
        let mut last = String::new();
        for attempt in 0..=self.config.retries {
            if attempt > 0 {
                std::thread::sleep(self.config.backoff * attempt);
            }
            match self.http.get(url).send() {
                Ok(r) if r.status().is_success() => {
                    return r
                        .bytes()
                        .map(|b| b.to_vec())
                        .map_err(|e| MeshyError::Io(e.to_string()));
                }
                Ok(r) if r.status().is_server_error() => last = format!("HTTP {}", r.status()),
                Ok(r) => {
                    return Err(MeshyError::Rejected {
                        status: r.status().as_u16(),
                        message: format!("downloading {url}"),
                    });
                }
                Err(e) => last = e.to_string(),
            }
        }
        Err(MeshyError::GaveUp { attempts: self.config.retries + 1, last })
    }

    /// One API request with its retries.
    fn send(
        &self,
        request: impl Fn() -> reqwest::blocking::RequestBuilder,
    ) -> Result<Value, MeshyError> {
        let mut attempts = 0;
        loop {
            attempts += 1;
            let outcome = match request().bearer_auth(&self.config.api_key).send() {
                Err(e) => Sent::Again { reason: format!("request failed: {e}"), wait: None },
                Ok(r) => {
                    let status = r.status().as_u16();
                    let wait = r
                        .headers()
                        .get("retry-after")
                        .and_then(|v| v.to_str().ok())
                        .and_then(|v| v.trim().parse::<f64>().ok())
                        .and_then(|s| Duration::try_from_secs_f64(s).ok());
                    let text = r.text().unwrap_or_default();
                    let body: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
                    let code = body["code"]
                        .as_str()
                        .or_else(|| body["error"]["code"].as_str())
                        .unwrap_or_default()
                        .to_string();
                    let message = body["message"]
                        .as_str()
                        .or_else(|| body["error"]["message"].as_str())
                        .map(str::to_string)
                        .unwrap_or_else(|| text.chars().take(300).collect());
                    let said = if code.is_empty() {
                        message.clone()
                    } else {
                        format!("{message} ({code})")
                    };
                    match status {
                        200..=299 if body.is_object() => Sent::Ok(body),
                        200..=299 => Sent::Fail(MeshyError::Protocol(format!(
                            "not a JSON object: {}",
                            text.chars().take(200).collect::<String>()
                        ))),
                        401 | 403 => Sent::Fail(MeshyError::Auth { status, message: said }),
                        402 => Sent::Fail(MeshyError::NoCredits(said)),
                        429 => Sent::Again {
                            reason: format!("HTTP 429: {said}"),
                            // Only rate_limit_exceeded carries Retry-After; the task limits
                            // are waited out with the backoff.
                            wait: if code == "rate_limit_exceeded" { wait } else { None },
                        },
                        408 | 500..=599 => {
                            Sent::Again { reason: format!("HTTP {status}: {said}"), wait }
                        }
                        _ => Sent::Fail(MeshyError::Rejected { status, message: said }),
                    }
                }
            };
            match outcome {
                Sent::Ok(v) => return Ok(v),
                Sent::Fail(e) => return Err(e),
                Sent::Again { reason, .. } if attempts > self.config.retries => {
                    return Err(MeshyError::GaveUp { attempts, last: reason });
                }
                Sent::Again { wait, .. } => {
                    let backoff = self.config.backoff.saturating_mul(1 << (attempts - 1).min(10));
                    std::thread::sleep(wait.unwrap_or(backoff));
                }
            }
        }
    }
}

impl tool::MeshSource for Meshy {
    fn mesh_for(&self, prompt: &str) -> Result<Mesh, String> {
        self.generate(prompt).map_err(|e| e.to_string())
    }
}

fn load(path: &Path) -> Result<Mesh, MeshyError> {
    geometry::io::load(path).map(Mesh::rotate_to_align).map_err(|e| MeshyError::Mesh(e.to_string()))
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), MeshyError> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, bytes)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| MeshyError::Io(format!("{}: {e}", path.display())))
}
