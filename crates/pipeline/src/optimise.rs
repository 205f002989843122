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
    Optimiser::check(options)?;
    let mut optimiser = match checkpoint {
        Some(c) => Optimiser::from_checkpoint(start, options, c)?,
        None => {
            let initial = evaluator.evaluate(task, start, options.seed);
            Optimiser::new(start, initial, options)?
        }
    };
    while !optimiser.finished() {
        let proposals = optimiser.ask();
        let evaluations: Vec<Evaluation> = proposals
            .par_iter()
            .map(|p| match &p.candidate {
                Ok(c) => evaluator.evaluate(task, c, options.seed),
                Err(reason) => Evaluation::failed(reason.clone()),
            })
            .collect();
        let (generation, checkpoint) = optimiser.tell(proposals, evaluations)?;
        on_generation(&generation, &checkpoint);
    }
    Ok(optimiser.finish())
}

/// One point CMA-ES asks about: its normalised coordinates and the candidate they decode
/// to (or why they do not).
#[derive(Debug, Clone, PartialEq)]
pub struct Proposal {
    pub x: Vec<f64>,
    pub candidate: Result<Candidate, String>,
}

/// The search one generation at a time, for callers that score candidates elsewhere (the
/// orchestrator puts them on the queue): [`Optimiser::ask`] for a generation's proposals,
/// score them however, [`Optimiser::tell`] the evaluations in the same order. After each
/// tell the checkpoint it returns resumes the search exactly ([`Optimiser::from_checkpoint`]),
/// also between an ask and its tell, since asking again from a checkpoint proposes the
/// same points.
#[derive(Debug, Clone)]
pub struct Optimiser {
    search: Search,
    generations_wanted: usize,
    es: Option<cmaes::Cmaes>,
    initial: Evaluation,
    best: (f64, Candidate, Evaluation, Vec<f64>),
    generations: Vec<Generation>,
    stopped: bool,
}

impl Optimiser {
    fn check(options: &OptimiseOptions) -> Result<(), PipelineError> {
        if options.population < 2 {
            return Err(PipelineError::Options {
                field: "population",
                rule: format!("must be at least 2, got {}", options.population),
            });
        }
        Ok(())
    }

    /// A fresh search around `start`, whose evaluation is `initial`.
    pub fn new(
        start: &Candidate,
        initial: Evaluation,
        options: &OptimiseOptions,
    ) -> Result<Optimiser, PipelineError> {
        Optimiser::check(options)?;
        let search = Search::new(start, options.freeze_tool, options.turns);
        let dimension = search.dimension();
        let es = if options.generations > 0 && dimension > 0 {
            Some(cmaes::Cmaes::new(cmaes::Options {
                x0: search.x0(),
                sigma0: options.sigma0,
                population: options.population,
                max_generations: options.generations as u64,
                bounds: Some(vec![(0.0, 1.0); dimension]),
                seed: options.seed,
                ..cmaes::Options::default()
            })?)
        } else {
            None
        };
        let best = (initial.score.p, start.clone(), initial.clone(), search.x0());
        let stopped = es.as_ref().is_some_and(|e| e.stop().is_some());
        Ok(Optimiser {
            search,
            generations_wanted: options.generations,
            es,
            initial,
            best,
            generations: Vec::new(),
            stopped,
        })
    }

    /// The search as `checkpoint` left it (made with the same start and options).
    pub fn from_checkpoint(
        start: &Candidate,
        options: &OptimiseOptions,
        checkpoint: Checkpoint,
    ) -> Result<Optimiser, PipelineError> {
        Optimiser::check(options)?;
        let search = Search::new(start, options.freeze_tool, options.turns);
        let dimension = search.dimension();
        if checkpoint.best_x.len() != dimension {
            return Err(PipelineError::Options {
                field: "checkpoint",
                rule: format!(
                    "was made for a {}-dimensional search, this one has {dimension}",
                    checkpoint.best_x.len()
                ),
            });
        }
        let es = cmaes::Cmaes::from_state(checkpoint.state)?;
        let stopped = es.stop().is_some();
        Ok(Optimiser {
            search,
            generations_wanted: options.generations,
            es: Some(es),
            best: (
                checkpoint.best_evaluation.score.p,
                checkpoint.best,
                checkpoint.best_evaluation,
                checkpoint.best_x,
            ),
            initial: checkpoint.initial,
            generations: checkpoint.generations,
            stopped,
        })
    }

    /// Whether the search has run its generations (or CMA-ES has stopped).
    pub fn finished(&self) -> bool {
        self.es.is_none() || self.stopped || self.generations.len() >= self.generations_wanted
    }

    /// The generations told so far.
    pub fn generations(&self) -> &[Generation] {
        &self.generations
    }

    pub fn initial(&self) -> &Evaluation {
        &self.initial
    }

    /// The next generation's proposals (none once [`Optimiser::finished`]).
    pub fn ask(&mut self) -> Vec<Proposal> {
        if self.finished() {
            return Vec::new();
        }
        let Some(es) = self.es.as_mut() else { return Vec::new() };
        es.ask()
            .into_iter()
            .map(|x| {
                let candidate = self.search.decode(&x);
                Proposal { x, candidate }
            })
            .collect()
    }

    /// The evaluations of the last [`Optimiser::ask`]'s proposals, in order: the
    /// generation's record and the checkpoint after it.
    pub fn tell(
        &mut self,
        proposals: Vec<Proposal>,
        evaluations: Vec<Evaluation>,
    ) -> Result<(Generation, Checkpoint), PipelineError> {
        let Some(es) = self.es.as_mut() else {
            return Err(PipelineError::Options {
                field: "tell",
                rule: "the search has no generation to tell (no dimension or none wanted)".into(),
            });
        };
        if proposals.len() != evaluations.len() {
            return Err(PipelineError::Options {
                field: "tell",
                rule: format!(
                    "{} evaluations for {} proposals",
                    evaluations.len(),
                    proposals.len()
                ),
            });
        }
        let scores: Vec<f64> = evaluations.iter().map(|e| e.score.p).collect();
        // CMA-ES minimises; the score is maximised.
        es.tell(&scores.iter().map(|p| 1.0 - p).collect::<Vec<_>>())?;
        for (p, e) in proposals.into_iter().zip(evaluations) {
            if let Ok(c) = p.candidate
                && e.score.p > self.best.0
            {
                self.best = (e.score.p, c, e, p.x);
            }
        }
        let generation = Generation {
            index: self.generations.len(),
            best: scores.iter().copied().fold(0.0, f64::max),
            best_so_far: self.best.0,
            scores,
        };
        self.generations.push(generation.clone());
        self.stopped = es.stop().is_some();
        let checkpoint = Checkpoint {
            state: es.state(),
            initial: self.initial.clone(),
            generations: self.generations.clone(),
            best: self.best.1.clone(),
            best_evaluation: self.best.2.clone(),
            best_x: self.best.3.clone(),
        };
        Ok((generation, checkpoint))
    }

    /// The result so far.
    pub fn finish(self) -> Optimised {
        let (_, best, best_evaluation, best_x) = self.best;
        Optimised {
            initial: self.initial,
            best,
            best_evaluation,
            best_x,
            names: self.search.names(),
            generations: self.generations,
            state: self.es.map(|e| e.state()),
        }
    }
}
