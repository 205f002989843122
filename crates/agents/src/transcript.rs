//! What a job's agents said and spent: the transcript (every request, reply, retry and
//! error as one JSON line) and the budget that stops the loop when it is spent.

use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

use serde::Serialize;
use serde_json::{Value, json};

use crate::chat::{ChatError, Usage};

/// A job's transcript, JSON Lines; shared by its clients. [`Transcript::none`] keeps
/// nothing (a library caller that does not want one).
#[derive(Debug, Clone, Default)]
pub struct Transcript {
    file: Option<Arc<Mutex<File>>>,
}

impl Transcript {
    pub fn none() -> Transcript {
        Transcript { file: None }
    }

    /// Append to `path`, creating it.
    pub fn append(path: &Path) -> std::io::Result<Transcript> {
        let file = std::fs::OpenOptions::new().create(true).append(true).open(path)?;
        Ok(Transcript { file: Some(Arc::new(Mutex::new(file))) })
    }

    fn write(&self, mut line: Value) {
        let Some(file) = &self.file else { return };
        let now = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).unwrap_or_default();
        line["unix_ms"] = json!(now.as_millis() as u64);
        let mut f = file.lock().unwrap_or_else(|p| p.into_inner());
        // A transcript that cannot be written must not stop the job; the error goes to the log.
        if let Err(e) = writeln!(f, "{line}") {
            eprintln!("warning: the transcript could not be written: {e}");
        }
    }

    pub fn request(&self, role: &str, attempt: u32, body: &Value) {
        self.write(json!({ "kind": "request", "role": role, "attempt": attempt, "body": body }));
    }

    pub fn reply(&self, role: &str, attempt: u32, status: u16, text: &str) {
        let body = serde_json::from_str::<Value>(text).unwrap_or_else(|_| json!(text));
        self.write(json!({
            "kind": "reply", "role": role, "attempt": attempt, "status": status, "body": body,
        }));
    }

    pub fn retry(&self, role: &str, attempt: u32, reason: &str, wait: Duration, elapsed: Duration) {
        self.write(json!({
            "kind": "retry", "role": role, "attempt": attempt, "reason": reason,
            "wait_s": wait.as_secs_f64(), "elapsed_s": elapsed.as_secs_f64(),
        }));
    }

    pub fn error(&self, role: &str, attempt: u32, error: &str) {
        self.write(json!({ "kind": "error", "role": role, "attempt": attempt, "error": error }));
    }

    /// An agent's own record: what it made of a reply (a verdict, validation errors).
    pub fn note(&self, role: &str, what: &str, detail: impl Serialize) {
        self.write(json!({ "kind": "note", "role": role, "what": what, "detail": detail }));
    }
}

/// What a job has spent on models.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Spent {
    pub calls: u64,
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
    pub usd: f64,
    /// Some of the tokens are estimates (a server sent no usage).
    pub estimated: bool,
}

/// A job's limit on model spending, shared by its clients. A call is refused once the
/// spending has reached a limit; the call that crosses it still finishes (its cost is
/// known only afterwards).
#[derive(Debug, Clone, Default)]
pub struct Budget {
    pub max_usd: Option<f64>,
    pub max_tokens: Option<u64>,
    spent: Arc<Mutex<Spent>>,
}

impl Budget {
    pub fn new(max_usd: Option<f64>, max_tokens: Option<u64>) -> Budget {
        Budget { max_usd, max_tokens, spent: Arc::default() }
    }

    pub fn unlimited() -> Budget {
        Budget::new(None, None)
    }

    pub fn spent(&self) -> Spent {
        *self.spent.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Refuse when a limit is reached.
    pub fn check(&self) -> Result<(), ChatError> {
        let s = self.spent();
        if let Some(max) = self.max_usd.filter(|&m| s.usd >= m) {
            return Err(ChatError::BudgetSpent(format!(
                "${:.4} spent of ${max:.4} in {} calls",
                s.usd, s.calls
            )));
        }
        if let Some(max) = self.max_tokens.filter(|&m| s.prompt_tokens + s.completion_tokens >= m) {
            return Err(ChatError::BudgetSpent(format!(
                "{} tokens used of {max} in {} calls",
                s.prompt_tokens + s.completion_tokens,
                s.calls
            )));
        }
        Ok(())
    }

    pub fn charge(&self, usage: &Usage, usd: f64) {
        let mut s = self.spent.lock().unwrap_or_else(|p| p.into_inner());
        s.calls += 1;
        s.prompt_tokens += usage.prompt_tokens;
        s.completion_tokens += usage.completion_tokens;
        s.usd += usd;
        s.estimated |= usage.estimated;
    }
}
