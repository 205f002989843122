//! Joint optimisation: CMA-ES over the [`Search`] space, each generation's rollouts in
//! parallel (rayon), each deterministic, so a run is a pure function of its inputs and
//! seed; the CMA-ES state after every generation can be saved and resumed.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tasks::TaskSpec;

use crate::evaluate::{Candidate, Evaluation, Evaluator};
use crate::search::Search;

/// How long and how wide to search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimiseOptions {
    pub population: usize,
    pub generations: usize,
    pub seed: u64,
    /// Initial step in the normalised space.
    pub sigma0: f64,
    /// Keep the tool as designed (the ablation "without tool optimisation").
    pub freeze_tool: bool,
    /// Search each move's rotation as well as its position.
    pub turns: bool,
}

impl Default for OptimiseOptions {
    fn default() -> OptimiseOptions {
        OptimiseOptions {
            population: 20,
            generations: 50,
            seed: 0,
            sigma0: 0.15,
            freeze_tool: false,
            turns: false,
        }
    }
}

/// One generation's scores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Generation {
    pub index: usize,
    pub scores: Vec<f64>,
    /// Best score of this generation and of the run so far.
    pub best: f64,
    pub best_so_far: f64,
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Optimised {
    pub initial: Evaluation,
    pub best: Candidate,
    pub best_evaluation: Evaluation,
    /// Best coordinates in the normalised space, and their names.
    pub best_x: Vec<f64>,
    pub names: Vec<String>,
    pub generations: Vec<Generation>,
    /// The CMA-ES state after the last generation, to resume from.
    pub state: Option<cmaes::State>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PipelineError {
    #[error("optimiser: {0}")]
    Optimiser(#[from] cmaes::CmaesError),
    #[error("options.{field}: {rule}")]
    Options { field: &'static str, rule: String },
}

/// Everything a run needs to go on after a generation: the CMA-ES state, the
/// generations so far and the best candidate found. Serialisable, so a run can stop after
/// any generation and resume with the same results as one that never stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub state: cmaes::State,
    pub initial: Evaluation,
    pub generations: Vec<Generation>,
    pub best: Candidate,
    pub best_evaluation: Evaluation,
    pub best_x: Vec<f64>,
}

/// Score `start`, then improve it for `options.generations` generations. `on_generation`
/// sees each generation as it ends with the checkpoint to resume from (progress bars,
/// checkpoints).
pub fn optimise(
    task: &TaskSpec,
    start: &Candidate,
    evaluator: &dyn Evaluator,
    options: &OptimiseOptions,
    on_generation: &mut dyn FnMut(&Generation, &Checkpoint),
) -> Result<Optimised, PipelineError> {
    resume(task, start, evaluator, options, None, on_generation)
}

/// [`optimise`], going on from `checkpoint` (made by a run with the same task, start and
/// options) when one is given: the generations it holds are not run again.
pub fn resume(
    task: &TaskSpec,
    start: &Candidate,
    evaluator: &dyn Evaluator,
    options: &OptimiseOptions,
    checkpoint: Option<Checkpoint>,
    on_generation: &mut dyn FnMut(&Generation, &Checkpoint),
) -> Result<Optimised, PipelineError> {
    if options.population < 2 {
        return Err(PipelineError::Options {
            field: "population",
            rule: format!("must be at least 2, got {}", options.population),
        });
    }
    let search = Search::new(start, options.freeze_tool, options.turns);
    let dimension = search.dimension();
    let fresh = || {
        cmaes::Cmaes::new(cmaes::Options {
            x0: search.x0(),
            sigma0: options.sigma0,
            population: options.population,
            max_generations: options.generations as u64,
            bounds: Some(vec![(0.0, 1.0); dimension]),
            seed: options.seed,
            ..cmaes::Options::default()
        })
    };
    let (initial, mut best, mut generations, mut es) = match checkpoint {
        Some(c) => {
            if c.best_x.len() != dimension {
                return Err(PipelineError::Options {
                    field: "checkpoint",
                    rule: format!(
                        "was made for a {}-dimensional search, this one has {dimension}",
                        c.best_x.len()
                    ),
                });
            }
            let es = cmaes::Cmaes::from_state(c.state)?;
            (
                c.initial,
                (c.best_evaluation.score.p, c.best, c.best_evaluation, c.best_x),
                c.generations,
                Some(es),
            )
        }
        None => {
            let initial = evaluator.evaluate(task, start, options.seed);
            let best = (initial.score.p, start.clone(), initial.clone(), search.x0());
            let es = if options.generations > 0 && dimension > 0 { Some(fresh()?) } else { None };
            (initial, best, Vec::new(), es)
        }
    };
    let mut stopped = es.as_ref().is_some_and(|e| e.stop().is_some());
    while let Some(es) = es.as_mut()
        && generations.len() < options.generations
        && !stopped
    {
        let index = generations.len();
        let xs = es.ask();
        let evaluated: Vec<(Option<Candidate>, Evaluation)> = xs
            .par_iter()
            .map(|x| match search.decode(x) {
                Ok(c) => {
                    let e = evaluator.evaluate(task, &c, options.seed);
                    (Some(c), e)
                }
                Err(reason) => (None, Evaluation::failed(reason)),
            })
            .collect();
        let scores: Vec<f64> = evaluated.iter().map(|(_, e)| e.score.p).collect();
        // CMA-ES minimises; the score is maximised.
        es.tell(&scores.iter().map(|p| 1.0 - p).collect::<Vec<_>>())?;
        for (x, (c, e)) in xs.iter().zip(evaluated) {
            if let Some(c) = c
                && e.score.p > best.0
            {
                best = (e.score.p, c, e, x.clone());
            }
        }
        let generation = Generation {
            index,
            best: scores.iter().copied().fold(0.0, f64::max),
            best_so_far: best.0,
            scores,
        };
        generations.push(generation.clone());
        let checkpoint = Checkpoint {
            state: es.state(),
            initial: initial.clone(),
            generations: generations.clone(),
            best: best.1.clone(),
            best_evaluation: best.2.clone(),
            best_x: best.3.clone(),
        };
        on_generation(&generation, &checkpoint);
        stopped = es.stop().is_some();
    }
    let state = es.map(|e| e.state());
    let (_, best_candidate, best_evaluation, best_x) = best;
    Ok(Optimised {
        initial,
        best: best_candidate,
        best_evaluation,
        best_x,
        names: search.names(),
        generations,
        state,
    })
}
