//! A job's options as stored with it (JSON in `jobs.options`), with `robotsmith run`'s
//! defaults, and the checks a submission must pass.

use serde::{Deserialize, Serialize};

/// How a job searches: the same knobs, and the same defaults, as `robotsmith run`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JobOptions {
    pub seed: u64,
    pub generations: u32,
    pub population: u32,
    pub coarse: f64,
    pub freeze_tool: bool,
    pub render: bool,
}

impl Default for JobOptions {
    fn default() -> JobOptions {
        JobOptions {
            seed: 0,
            generations: 2,
            population: 6,
            coarse: 2.0,
            freeze_tool: false,
            render: true,
        }
    }
}

/// The most generations and candidates a job may ask for.
pub const MAX_GENERATIONS: u32 = 1000;
pub const MAX_POPULATION: u32 = 512;

impl JobOptions {
    /// `Err("options.FIELD: rule")` for the first broken rule.
    pub fn validate(&self) -> Result<(), String> {
        if !(2..=MAX_POPULATION).contains(&self.population) {
            return Err(format!(
                "options.population: must be within [2, {MAX_POPULATION}], got {}",
                self.population
            ));
        }
        if self.generations > MAX_GENERATIONS {
            return Err(format!(
                "options.generations: must be at most {MAX_GENERATIONS}, got {}",
                self.generations
            ));
        }
        tasks::check_coarse(self.coarse).map_err(|rule| format!("options.coarse: {rule}"))?;
        Ok(())
    }

    /// The method the job runs, as `robotsmith run` picks it.
    pub fn method(&self) -> pipeline::Method {
        if self.freeze_tool { pipeline::Method::FrozenTool } else { pipeline::Method::Ours }
    }

    pub fn optimise(&self) -> pipeline::OptimiseOptions {
        pipeline::OptimiseOptions {
            population: self.population as usize,
            generations: self.generations as usize,
            seed: self.seed,
            freeze_tool: self.freeze_tool,
            ..pipeline::OptimiseOptions::default()
        }
    }

    /// The options of a gRPC submission, defaults for what it leaves out.
    pub fn from_rpc(o: Option<&rpc::v1::JobOptions>) -> JobOptions {
        let d = JobOptions::default();
        let Some(o) = o else { return d };
        JobOptions {
            seed: o.seed.unwrap_or(d.seed),
            generations: o.generations.unwrap_or(d.generations),
            population: o.population.unwrap_or(d.population),
            coarse: o.coarse.unwrap_or(d.coarse),
            freeze_tool: o.freeze_tool.unwrap_or(d.freeze_tool),
            render: o.render.unwrap_or(d.render),
        }
    }
}
