//! Where the agents' models are: a TOML file and environment variables, the environment
//! winning. With no base URL anywhere, nothing is configured and the offline designer runs.
//!
//! ```toml
//! # robotsmith.toml (or the file named by ROBOTSMITH_CONFIG)
//! [model]
//! base_url = "http://localhost:11434/v1"   # ROBOTSMITH_MODEL_BASE_URL
//! model = "qwen2.5vl:7b"                   # ROBOTSMITH_MODEL: every role's default
//! # api_key: ROBOTSMITH_MODEL_API_KEY or OPENAI_API_KEY only, never in the file
//! temperature = 0.2
//! timeout = 120                            # seconds per request
//! retries = 4
//! structured = "json_schema"               # or "json_object"
//! price = { input = 0.15, output = 0.6 }   # dollars per million tokens
//!
//! [roles]                                  # ROBOTSMITH_PROPOSER_MODEL, _CRITIC_, _TOOL_USER_
//! critic = "gpt-4o"
//!
//! [budget]
//! usd = 2.0                                # ROBOTSMITH_MODEL_BUDGET_USD
//! tokens = 2000000                         # ROBOTSMITH_MODEL_BUDGET_TOKENS
//!
//! [limits]
//! repairs = 3
//! rounds = 6
//! ```

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;

use crate::chat::{ChatClient, ChatConfig, ChatError, Price, Structured};
use crate::model::{Limits, ModelAgents};
use crate::transcript::{Budget, Transcript};

/// The agents' configuration as read.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentsConfig {
    /// The shared endpoint settings, with the default model.
    pub model: ChatConfig,
    pub proposer_model: Option<String>,
    pub critic_model: Option<String>,
    pub tool_user_model: Option<String>,
    pub budget_usd: Option<f64>,
    pub budget_tokens: Option<u64>,
    pub limits: Limits,
    /// Where it was read from, for `robotsmith doctor`.
    pub sources: Vec<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    model: FileModel,
    #[serde(default)]
    roles: FileRoles,
    #[serde(default)]
    budget: FileBudget,
    #[serde(default)]
    limits: Option<Limits>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileModel {
    base_url: Option<String>,
    model: Option<String>,
    temperature: Option<f64>,
    max_tokens: Option<u32>,
    timeout: Option<f64>,
    retries: Option<u32>,
    structured: Option<Structured>,
    price: Option<Price>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRoles {
    proposer: Option<String>,
    critic: Option<String>,
    tool_user: Option<String>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileBudget {
    usd: Option<f64>,
    tokens: Option<u64>,
}

/// A bad setting: where it came from, which field, which rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{origin}: {field}: {rule}")]
pub struct ConfigError {
    /// The file, `$VARIABLE` or `config` (the two together).
    pub origin: String,
    pub field: String,
    pub rule: String,
}

fn bad(origin: &str, field: &str, rule: impl Into<String>) -> ConfigError {
    ConfigError { origin: origin.into(), field: field.into(), rule: rule.into() }
}

/// The config file to read: `ROBOTSMITH_CONFIG`, else `robotsmith.toml` in the working
/// directory if it exists.
pub fn default_file(env: &dyn Fn(&str) -> Option<String>) -> Option<PathBuf> {
    match env("ROBOTSMITH_CONFIG") {
        Some(p) => Some(PathBuf::from(p)),
        None => Some(PathBuf::from("robotsmith.toml")).filter(|p| p.exists()),
    }
}

impl AgentsConfig {
    /// From the process's environment and its config file; `None` when no endpoint is set.
    pub fn from_env() -> Result<Option<AgentsConfig>, ConfigError> {
        let env = |k: &str| std::env::var(k).ok().filter(|v| !v.trim().is_empty());
        AgentsConfig::load(default_file(&env).as_deref(), &env)
    }

    /// From `file` (if given) and `env`, the environment winning.
    pub fn load(
        file: Option<&Path>,
        env: &dyn Fn(&str) -> Option<String>,
    ) -> Result<Option<AgentsConfig>, ConfigError> {
        let mut sources = Vec::new();
        let parsed: File = match file {
            Some(path) => {
                let name = path.display().to_string();
                let text = std::fs::read_to_string(path)
                    .map_err(|e| bad(&name, "file", format!("cannot be read: {e}")))?;
                sources.push(name.clone());
                toml::from_str(&text).map_err(|e| {
                    bad(&name, "toml", e.to_string().lines().collect::<Vec<_>>().join(" "))
                })?
            }
            None => File::default(),
        };
        let used = std::cell::RefCell::new(Vec::new());
        let from_env = |key: &str| {
            let v = env(key);
            if v.is_some() {
                used.borrow_mut().push(format!("${key}"));
            }
            v
        };
        let base_url = from_env("ROBOTSMITH_MODEL_BASE_URL").or(parsed.model.base_url);
        let Some(base_url) = base_url else { return Ok(None) };
        let model = from_env("ROBOTSMITH_MODEL").or(parsed.model.model).ok_or_else(|| {
            bad("config", "model.model", "must be set (or ROBOTSMITH_MODEL) with a base_url")
        })?;
        let mut chat = ChatConfig::new(base_url, model);
        chat.api_key = from_env("ROBOTSMITH_MODEL_API_KEY").or_else(|| from_env("OPENAI_API_KEY"));
        chat.temperature = parsed.model.temperature;
        if let Some(t) = chat.temperature.filter(|t| !(0.0..=2.0).contains(t)) {
            return Err(bad(
                "config",
                "model.temperature",
                format!("must be within [0, 2], got {t}"),
            ));
        }
        if let Some(m) = parsed.model.max_tokens {
            if m == 0 {
                return Err(bad("config", "model.max_tokens", "must be at least 1"));
            }
            chat.max_tokens = m;
        }
        if let Some(t) = parsed.model.timeout {
            chat.timeout = Duration::try_from_secs_f64(t)
                .ok()
                .filter(|d| !d.is_zero())
                .ok_or_else(|| bad("config", "model.timeout", format!("must be > 0 s, got {t}")))?;
        }
        if let Some(r) = parsed.model.retries {
            chat.retries = r;
        }
        if let Some(s) = parsed.model.structured {
            chat.structured = s;
        }
        if let Some(p) = parsed.model.price {
            if !(p.input >= 0.0 && p.output >= 0.0) {
                return Err(bad("config", "model.price", "input and output must be >= 0"));
            }
            chat.price = p;
        }
        let number = |key: &str, v: Option<String>| -> Result<Option<f64>, ConfigError> {
            v.map(|s| {
                s.trim().parse::<f64>().ok().filter(|x| x.is_finite() && *x >= 0.0).ok_or_else(
                    || bad(&format!("${key}"), key, format!("must be a number >= 0, got '{s}'")),
                )
            })
            .transpose()
        };
        let budget_usd =
            number("ROBOTSMITH_MODEL_BUDGET_USD", from_env("ROBOTSMITH_MODEL_BUDGET_USD"))?
                .or(parsed.budget.usd);
        if let Some(u) = budget_usd.filter(|u| !(u.is_finite() && *u >= 0.0)) {
            return Err(bad("config", "budget.usd", format!("must be >= 0, got {u}")));
        }
        let budget_tokens =
            number("ROBOTSMITH_MODEL_BUDGET_TOKENS", from_env("ROBOTSMITH_MODEL_BUDGET_TOKENS"))?
                .map(|t| t as u64)
                .or(parsed.budget.tokens);
        let config = AgentsConfig {
            proposer_model: from_env("ROBOTSMITH_PROPOSER_MODEL").or(parsed.roles.proposer),
            critic_model: from_env("ROBOTSMITH_CRITIC_MODEL").or(parsed.roles.critic),
            tool_user_model: from_env("ROBOTSMITH_TOOL_USER_MODEL").or(parsed.roles.tool_user),
            model: chat,
            budget_usd,
            budget_tokens,
            limits: parsed.limits.unwrap_or_default(),
            sources: sources.into_iter().chain(used.take()).collect(),
        };
        // Fail on a bad URL now, not at the first call.
        ChatClient::new(config.model.clone(), "check", Transcript::none(), Budget::unlimited())
            .map_err(|e| bad("config", "model.base_url", e.to_string()))?;
        Ok(Some(config))
    }

    /// The endpoint settings for one role (its own model if it has one).
    pub fn client_config(&self, role: &str) -> ChatConfig {
        let own = match role {
            "proposer" => &self.proposer_model,
            "critic" => &self.critic_model,
            "tool_user" => &self.tool_user_model,
            _ => &None,
        };
        ChatConfig {
            model: own.clone().unwrap_or_else(|| self.model.model.clone()),
            ..self.model.clone()
        }
    }

    /// The three agents of one job, sharing its transcript and budget.
    pub fn agents(
        &self,
        transcript: Transcript,
        build: tool::BuildOptions,
    ) -> Result<ModelAgents, ChatError> {
        let budget = Budget::new(self.budget_usd, self.budget_tokens);
        let client = |role: &str| {
            ChatClient::new(self.client_config(role), role, transcript.clone(), budget.clone())
        };
        Ok(ModelAgents {
            proposer: client("proposer")?,
            critic: client("critic")?,
            tool_user: client("tool_user")?,
            limits: self.limits,
            build,
            transcript,
            budget,
        })
    }
}
