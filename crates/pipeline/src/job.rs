//! The main job (design, build, plan, optimise, report) as a state machine with no IO, no
//! clock and no threads: [`Job::next`] says what it needs next as a [`Step`] (a design for
//! a method, a built tool, scores for keyed candidates, an artifact to keep, a checkpoint
//! to restore or to record) and the caller answers it with the matching [`Answer`] when it
//! asks again, until [`Step::Done`] hands over the [`Summary`]. `robotsmith run` answers in
//! process (the local simulator, files); the orchestrator answers over gRPC, the queue and
//! the store. Every rule of the job lives here, once, so both give the same numbers.
//!
//! A job is resumable from any step: a fresh [`Job`] asks for the design first (a driver
//! that kept it answers with the kept one), then whether a checkpoint exists ([`Step::Restore`])
//! and goes on from it; scores are asked for under keys that name the candidate
//! (`initial`, `g{G}:c{I}`, `report:best`, `report:start`), which are the same on every
//! resumption, so a driver that keeps scores by key never runs a rollout twice.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use sim::rollout::ActionStatus;
use tasks::{Affordance, Score, TaskSpec};
use tool::ToolDesign;

use crate::evaluate::{Candidate, Evaluation};
use crate::method::Method;
use crate::optimise::{Checkpoint, Generation, OptimiseOptions, Optimised, Optimiser, Proposal};
use crate::report::{Rescore, scores_csv, scores_svg};

/// The most generations and candidates a job may ask for.
pub const MAX_GENERATIONS: u32 = 1000;
pub const MAX_POPULATION: u32 = 512;

/// How a job searches. One type for every door a job comes in by: the CLI's flags, the
/// REST body, the gRPC message and the stored `jobs.options` all become this.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JobOptions {
    pub seed: u64,
    /// CMA-ES generations. The default is a small budget, 13 rollouts in all, so that a
    /// dough task finishes in about ten minutes on a 2-core laptop; the paper's is 50.
    pub generations: u32,
    /// Candidates per generation (the paper's: 20).
    pub population: u32,
    /// Search on an MPM grid this many times coarser than the task's, then score the start
    /// and the best on the task's own grid (within [`tasks::COARSE`]).
    pub coarse: f64,
    /// Keep the tool as designed and search only the plan (the method `frozen_tool`).
    pub freeze_tool: bool,
    /// Render the best tool (and, in process, its rollout) at the end.
    pub render: bool,
    /// The row of the paper's tables the job runs: how it starts and what it searches.
    pub method: Method,
    /// CMA-ES's initial step in the normalised search space, within (0, 1].
    pub sigma0: f64,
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
            method: Method::Ours,
            sigma0: OptimiseOptions::default().sigma0,
        }
    }
}

/// An option that breaks its rule: `options.FIELD: rule`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("options.{field}: {rule}")]
pub struct OptionsError {
    pub field: &'static str,
    pub rule: String,
}

impl JobOptions {
    /// The first broken rule, by field.
    pub fn validate(&self) -> Result<(), OptionsError> {
        if !(2..=MAX_POPULATION).contains(&self.population) {
            return Err(OptionsError {
                field: "population",
                rule: format!("must be within [2, {MAX_POPULATION}], got {}", self.population),
            });
        }
        if self.generations > MAX_GENERATIONS {
            return Err(OptionsError {
                field: "generations",
                rule: format!("must be at most {MAX_GENERATIONS}, got {}", self.generations),
            });
        }
        tasks::check_coarse(self.coarse).map_err(|rule| OptionsError { field: "coarse", rule })?;
        if !(self.sigma0 > 0.0 && self.sigma0 <= 1.0) {
            return Err(OptionsError {
                field: "sigma0",
                rule: format!("must be within (0, 1], got {}", self.sigma0),
            });
        }
        if self.freeze_tool && !matches!(self.method, Method::Ours | Method::FrozenTool) {
            return Err(OptionsError {
                field: "freeze_tool",
                rule: format!(
                    "is the method frozen_tool, and the method is {}",
                    self.method.name()
                ),
            });
        }
        Ok(())
    }

    /// The method the job runs (`freeze_tool` makes ours `frozen_tool`).
    pub fn method(&self) -> Method {
        if self.freeze_tool { Method::FrozenTool } else { self.method }
    }

    /// The search the method runs: none (no generations) for one that does not search.
    pub fn optimise(&self) -> OptimiseOptions {
        let base = OptimiseOptions {
            population: self.population as usize,
            generations: self.generations as usize,
            seed: self.seed,
            sigma0: self.sigma0,
            ..OptimiseOptions::default()
        };
        self.method().options(&base).unwrap_or(OptimiseOptions { generations: 0, ..base })
    }
}

/// The stages a job goes through, as the store and the dashboard show them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    Design,
    Build,
    Plan,
    Optimise,
    Report,
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Design => "design",
            Stage::Build => "build",
            Stage::Plan => "plan",
            Stage::Optimise => "optimise",
            Stage::Report => "report",
        }
    }
}

/// Who proposed the tool and the plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Designer {
    /// The deterministic rules, no model.
    #[default]
    Offline,
    /// The proposer, critic and tool-user agents on a model endpoint.
    Model,
}

/// What the designer proposed, kept once per job (a model designer costs money, so a
/// resumed job never asks again).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignRecord {
    /// The designer's proposal (none for the gripper alone).
    #[serde(default)]
    pub proposal: Option<designers::Design>,
    /// The starting candidate: the tool and the plan for it.
    pub candidate: Candidate,
    /// What chose the tool, in a sentence.
    #[serde(default)]
    pub note: String,
    #[serde(default)]
    pub designer: Designer,
}

/// A tool as built for the job: its mesh as files (STL, OBJ, and GLB with the graspable
/// part coloured) and the builder's report (from which the job writes the URDF, at the
/// task's tool mass).
#[derive(Debug, Clone, PartialEq)]
pub struct Built {
    pub stl: Vec<u8>,
    pub obj: String,
    pub glb: Vec<u8>,
    pub report: Box<tool::BuildReport>,
}

impl DesignRecord {
    /// The offline designer's record of a method's start.
    pub fn offline(start: &crate::method::Start) -> DesignRecord {
        DesignRecord {
            proposal: start.design.clone(),
            candidate: start.candidate.clone(),
            note: start.note.clone(),
            designer: Designer::Offline,
        }
    }
}

impl Built {
    /// A tool built in this process, as the job keeps it.
    pub fn of(built: &tool::BuiltTool) -> Built {
        Built {
            stl: geometry::io::to_stl(&built.mesh),
            obj: geometry::io::to_obj(&built.mesh),
            glb: tool::export::glb(built),
            report: Box::new(built.report.clone()),
        }
    }
}

/// How one candidate scored, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    pub evaluation: Evaluation,
    /// The worker that ran it and how long it took, when the driver knows.
    pub worker: Option<String>,
    pub seconds: Option<f64>,
    /// Never rolled out (it did not decode, or its rollout job died).
    pub failed: bool,
}

impl Scored {
    /// A candidate rolled out (in this process: no worker), taking `seconds` when timed.
    pub fn rolled_out(evaluation: Evaluation, seconds: Option<f64>) -> Scored {
        Scored { evaluation, worker: None, seconds, failed: false }
    }

    pub fn failed(reason: String) -> Scored {
        Scored { evaluation: Evaluation::failed(reason), worker: None, seconds: None, failed: true }
    }
}

/// A file of the job's results.
#[derive(Debug, Clone, PartialEq)]
pub struct Artifact {
    pub name: &'static str,
    pub media_type: &'static str,
    pub bytes: Vec<u8>,
}

/// One candidate of a recorded generation.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateRecord {
    pub index: u32,
    /// Its point in the normalised search space.
    pub x: Vec<f64>,
    pub score: f64,
    pub failed: bool,
    pub reason: Option<String>,
    pub worker: Option<String>,
    pub seconds: Option<f64>,
}

/// A generation to record, with the checkpoint that resumes the search after it.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub generation: Generation,
    pub mean: f64,
    pub worst: f64,
    pub candidates: Vec<CandidateRecord>,
    pub checkpoint: Checkpoint,
}

/// Which task a score is asked on: the search's (perhaps a coarser grid) or the task as
/// written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Grid {
    Search,
    Task,
}

/// The renders of the best tool: the artifacts' names, or why there are none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Renders {
    Views(Vec<String>),
    Not(String),
}

/// What a job needs next.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// The job enters this stage (answer [`Answer::Next`]).
    Stage(Stage),
    /// A design for this method: answer [`Answer::Design`].
    Design { method: Method },
    /// This tool built: answer [`Answer::Built`] (`Err` with the rule it breaks).
    Build(ToolDesign),
    /// Keep this artifact (answer [`Answer::Next`]).
    Keep(Artifact),
    /// The last recorded checkpoint, if any: answer [`Answer::Checkpoint`].
    Restore,
    /// Scores for these keyed candidates on [`Job::task_on`]`(grid)` with the job's seed,
    /// in order: answer [`Answer::Scores`]. A candidate that did not decode carries why,
    /// and scores [`Scored::failed`] with it.
    Score { grid: Grid, candidates: Vec<(String, Result<Candidate, String>)> },
    /// Record this generation and its checkpoint, together (answer [`Answer::Next`]).
    Record(Box<Record>),
    /// Render the best tool and, where the driver can, the best candidate's rollout:
    /// answer [`Answer::Rendered`].
    Render { tool: Box<ToolDesign>, best: Box<Candidate> },
    /// The job is over.
    Done(Box<Summary>),
}

impl Step {
    /// The step's kind, by name (for logs and for stopping a driver at a step in tests).
    pub fn kind(&self) -> &'static str {
        match self {
            Step::Stage(_) => "stage",
            Step::Design { .. } => "design",
            Step::Build(_) => "build",
            Step::Keep(_) => "keep",
            Step::Restore => "restore",
            Step::Score { .. } => "score",
            Step::Record(_) => "record",
            Step::Render { .. } => "render",
            Step::Done(_) => "done",
        }
    }

    pub const KINDS: [&'static str; 9] =
        ["stage", "design", "build", "keep", "restore", "score", "record", "render", "done"];
}

/// The caller's answer to the last step.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    /// Done as asked; nothing to hand back (and the first call's answer).
    Next,
    Design(Box<DesignRecord>),
    Built(Result<Built, String>),
    Checkpoint(Option<Box<Checkpoint>>),
    Scores(Vec<Scored>),
    Rendered(Renders),
}

/// How a job ended, as stored with it and written to `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub task: String,
    pub method: Method,
    #[serde(default)]
    pub designer: Designer,
    /// What chose the tool.
    pub note: String,
    pub affordance: Option<Affordance>,
    pub rationale: Option<String>,
    pub seed: u64,
    pub population: u32,
    pub generations: u32,
    pub coarse: f64,
    /// The start and the best on the task as written.
    pub initial_score: Score,
    pub best_score: Score,
    /// The same on the search's grid.
    pub search_initial_score: Score,
    pub search_best_score: Score,
    pub success: bool,
    pub best_statuses: Vec<ActionStatus>,
    /// The best point in the normalised search space, and its coordinates' names.
    pub best_x: Vec<f64>,
    pub names: Vec<String>,
    pub renders: Renders,
}

/// A job's best score so far, from its stored summary and last checkpoint (as JSON): once
/// done, the summary's (scored on the task as written); before, the checkpoint's (the
/// start's score counts too). The gRPC service and the REST API both report it by this
/// rule. Only the scores are read, through the fields' types.
pub fn best_so_far(
    summary: Option<&serde_json::Value>,
    checkpoint: Option<&serde_json::Value>,
) -> Option<f64> {
    #[derive(Deserialize)]
    struct P {
        p: f64,
    }
    #[derive(Deserialize)]
    struct Done {
        best_score: P,
    }
    #[derive(Deserialize)]
    struct Evaluated {
        score: P,
    }
    #[derive(Deserialize)]
    struct Searched {
        best_evaluation: Evaluated,
    }
    let done = summary.and_then(|s| Done::deserialize(s).ok()).map(|d| d.best_score.p);
    let searched = checkpoint.and_then(|c| Searched::deserialize(c).ok());
    done.or(searched.map(|s| s.best_evaluation.score.p))
}

/// Why a job cannot go on. Each is a broken rule (the job fails with it); a driver's own
/// outages are the driver's to wait out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JobError {
    #[error(transparent)]
    Options(#[from] OptionsError),
    #[error(transparent)]
    Pipeline(#[from] crate::PipelineError),
    /// The designed (or the best) tool does not build.
    #[error("{0}")]
    Build(String),
    /// The caller answered something the step did not ask, or asked after the end.
    #[error("the job was answered out of turn: {0}")]
    OutOfTurn(String),
}

/// What the job waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Waiting {
    Nothing,
    Design,
    StartBuilt,
    Checkpoint,
    Initial,
    Generation,
    Rescored,
    BestBuilt,
    Rendered,
    Over,
}

/// One job, from its task and options to its summary.
#[derive(Debug, Clone)]
pub struct Job {
    task: TaskSpec,
    search_task: TaskSpec,
    options: JobOptions,
    waiting: Waiting,
    /// Steps decided that need no answer, then at most one that does.
    queue: VecDeque<Step>,
    design: Option<DesignRecord>,
    optimiser: Option<Optimiser>,
    proposals: Vec<Proposal>,
    result: Option<Optimised>,
    rescore: Option<Rescore>,
    reported: Option<(Evaluation, Evaluation)>,
    renders: Renders,
}

fn pretty<T: Serialize>(name: &'static str, value: &T) -> Step {
    // Plain data always serialises; a failure would be a bug, kept visible in the file.
    let bytes = serde_json::to_vec_pretty(value)
        .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}").into_bytes());
    Step::Keep(Artifact { name, media_type: "application/json", bytes })
}

fn out_of_turn(waiting: Waiting, answer: &Answer) -> JobError {
    JobError::OutOfTurn(format!("waiting for {waiting:?}, answered {answer:?}"))
}

impl Job {
    /// A job of `task` with `options`, checked.
    pub fn new(task: TaskSpec, options: JobOptions) -> Result<Job, JobError> {
        options.validate()?;
        let search_task = task.coarsened(options.coarse);
        let mut queue = VecDeque::new();
        queue.push_back(Step::Stage(Stage::Design));
        queue.push_back(Step::Design { method: options.method() });
        Ok(Job {
            task,
            search_task,
            options,
            waiting: Waiting::Nothing,
            queue,
            design: None,
            optimiser: None,
            proposals: Vec::new(),
            result: None,
            rescore: None,
            reported: None,
            renders: Renders::Not("not rendered: not asked for".into()),
        })
    }

    pub fn options(&self) -> &JobOptions {
        &self.options
    }

    /// The task a [`Step::Score`] means.
    pub fn task_on(&self, grid: Grid) -> &TaskSpec {
        match grid {
            Grid::Search => &self.search_task,
            Grid::Task => &self.task,
        }
    }

    /// Takes the answer to the last step and says what the job needs next.
    pub fn next(&mut self, answer: Answer) -> Result<Step, JobError> {
        self.take(answer)?;
        let step = self
            .queue
            .pop_front()
            .ok_or_else(|| JobError::OutOfTurn("asked again after the job was done".to_string()))?;
        self.waiting = match &step {
            Step::Design { .. } => Waiting::Design,
            Step::Build(_) if self.result.is_none() => Waiting::StartBuilt,
            Step::Build(_) => Waiting::BestBuilt,
            Step::Restore => Waiting::Checkpoint,
            Step::Score { .. } if self.optimiser.is_none() => Waiting::Initial,
            Step::Score { .. } if self.result.is_none() => Waiting::Generation,
            Step::Score { .. } => Waiting::Rescored,
            Step::Render { .. } => Waiting::Rendered,
            Step::Done(_) => Waiting::Over,
            Step::Stage(_) | Step::Keep(_) | Step::Record(_) => Waiting::Nothing,
        };
        Ok(step)
    }

    fn take(&mut self, answer: Answer) -> Result<(), JobError> {
        match (self.waiting, answer) {
            (Waiting::Nothing, Answer::Next) => Ok(()),
            (Waiting::Design, Answer::Design(record)) => {
                self.designed(*record);
                Ok(())
            }
            (Waiting::StartBuilt, Answer::Built(built)) => {
                let built = built.map_err(|e| {
                    JobError::Build(format!("the designed tool does not build: {e}"))
                })?;
                let design = self.design.as_ref().map(|d| &d.candidate.tool);
                if let Some(Some(tool)) = design {
                    self.queue.push_back(pretty("design.json", tool));
                }
                self.queue.push_back(pretty("build_report.json", &built.report));
                self.planned();
                Ok(())
            }
            (Waiting::Checkpoint, Answer::Checkpoint(checkpoint)) => {
                let start = self.start()?.clone();
                match checkpoint {
                    Some(c) => {
                        let optimiser =
                            Optimiser::from_checkpoint(&start, &self.options.optimise(), *c)?;
                        self.optimiser = Some(optimiser);
                        self.generation()
                    }
                    None => {
                        let candidates = vec![("initial".to_string(), Ok(start))];
                        self.queue.push_back(Step::Score { grid: Grid::Search, candidates });
                        Ok(())
                    }
                }
            }
            (Waiting::Initial, Answer::Scores(scores)) => {
                let start = self.start()?.clone();
                let initial = one(scores)?.evaluation;
                let optimiser = Optimiser::new(&start, initial, &self.options.optimise())?;
                self.optimiser = Some(optimiser);
                self.generation()
            }
            (Waiting::Generation, Answer::Scores(scores)) => self.told(scores),
            (Waiting::Rescored, Answer::Scores(scores)) => {
                self.rescored(scores.into_iter().map(|s| s.evaluation).collect())
            }
            (Waiting::BestBuilt, Answer::Built(built)) => {
                let built = built
                    .map_err(|e| JobError::Build(format!("the best tool does not build: {e}")))?;
                let result = self.result()?;
                let best = result.best.clone();
                self.queue.push_back(Step::Keep(Artifact {
                    name: "tool.stl",
                    media_type: "model/stl",
                    bytes: built.stl,
                }));
                self.queue.push_back(Step::Keep(Artifact {
                    name: "tool.obj",
                    media_type: "model/obj",
                    bytes: built.obj.into_bytes(),
                }));
                self.queue.push_back(Step::Keep(Artifact {
                    name: "tool.glb",
                    media_type: "model/gltf-binary",
                    bytes: built.glb,
                }));
                // The URDF names the OBJ beside it, at the mass the task gives the tool.
                let urdf = tool::export::urdf(&built.report, self.task.tool.mass, "tool.obj");
                self.queue.push_back(Step::Keep(Artifact {
                    name: "tool.urdf",
                    media_type: "application/xml",
                    bytes: urdf.into_bytes(),
                }));
                if let Some(tool) = &best.tool {
                    self.queue.push_back(pretty("best_design.json", tool));
                    if self.options.render {
                        let tool = Box::new(tool.clone());
                        self.queue.push_back(Step::Render { tool, best: Box::new(best) });
                        return Ok(());
                    }
                }
                self.finish()
            }
            (Waiting::Rendered, Answer::Rendered(renders)) => {
                self.renders = renders;
                self.finish()
            }
            (waiting, answer) => Err(out_of_turn(waiting, &answer)),
        }
    }

    fn start(&self) -> Result<&Candidate, JobError> {
        self.design
            .as_ref()
            .map(|d| &d.candidate)
            .ok_or_else(|| JobError::OutOfTurn("no design yet".into()))
    }

    fn result(&self) -> Result<&Optimised, JobError> {
        self.result.as_ref().ok_or_else(|| JobError::OutOfTurn("the search is not over".into()))
    }

    fn designed(&mut self, record: DesignRecord) {
        self.queue.push_back(Step::Stage(Stage::Build));
        let tool = record.candidate.tool.clone();
        self.design = Some(record);
        match tool {
            Some(tool) => self.queue.push_back(Step::Build(tool)),
            None => self.planned(),
        }
    }

    fn planned(&mut self) {
        self.queue.push_back(Step::Stage(Stage::Plan));
        if let Some(d) = &self.design {
            self.queue.push_back(pretty("plan.json", &d.candidate.plan));
        }
        self.queue.push_back(Step::Stage(Stage::Optimise));
        self.queue.push_back(Step::Restore);
    }

    /// The next generation's scores, or the report once the search is over.
    fn generation(&mut self) -> Result<(), JobError> {
        let optimiser =
            self.optimiser.as_mut().ok_or_else(|| JobError::OutOfTurn("no search yet".into()))?;
        if !optimiser.finished() {
            let index = optimiser.generations().len();
            self.proposals = optimiser.ask();
            let candidates = self
                .proposals
                .iter()
                .enumerate()
                .map(|(i, p)| (format!("g{index}:c{i}"), p.candidate.clone()))
                .collect();
            self.queue.push_back(Step::Score { grid: Grid::Search, candidates });
            return Ok(());
        }
        let result = optimiser.clone().finish();
        self.queue.push_back(Step::Stage(Stage::Report));
        let start = self.start()?;
        let rescore = Rescore::new(&self.task, &self.search_task, start, &result);
        let mut wanted = Vec::new();
        if rescore.best {
            wanted.push(("report:best".to_string(), Ok(result.best.clone())));
        }
        if rescore.start {
            wanted.push(("report:start".to_string(), Ok(start.clone())));
        }
        self.result = Some(result);
        self.rescore = Some(rescore);
        if wanted.is_empty() {
            self.rescored(Vec::new())
        } else {
            self.queue.push_back(Step::Score { grid: Grid::Task, candidates: wanted });
            Ok(())
        }
    }

    fn told(&mut self, scores: Vec<Scored>) -> Result<(), JobError> {
        let optimiser =
            self.optimiser.as_mut().ok_or_else(|| JobError::OutOfTurn("no search yet".into()))?;
        let proposals = std::mem::take(&mut self.proposals);
        if scores.len() != proposals.len() {
            return Err(JobError::OutOfTurn(format!(
                "{} scores for {} candidates",
                scores.len(),
                proposals.len()
            )));
        }
        let candidates = proposals
            .iter()
            .zip(&scores)
            .enumerate()
            .map(|(i, (p, s))| CandidateRecord {
                index: i as u32,
                x: p.x.clone(),
                score: s.evaluation.score.p,
                failed: s.failed,
                reason: s.evaluation.failure.clone(),
                worker: s.worker.clone(),
                seconds: s.seconds,
            })
            .collect();
        let evaluations = scores.into_iter().map(|s| s.evaluation).collect();
        let (generation, checkpoint) = optimiser.tell(proposals, evaluations)?;
        let n = generation.scores.len().max(1) as f64;
        let record = Record {
            mean: generation.scores.iter().sum::<f64>() / n,
            worst: generation.scores.iter().copied().fold(1.0, f64::min),
            generation,
            candidates,
            checkpoint,
        };
        self.queue.push_back(Step::Record(Box::new(record)));
        self.generation()
    }

    fn rescored(&mut self, evaluations: Vec<Evaluation>) -> Result<(), JobError> {
        let result = self.result()?;
        let rescore = self.rescore.ok_or_else(|| JobError::OutOfTurn("no report yet".into()))?;
        let mut again = evaluations.into_iter();
        let best = rescore.best.then(|| again.next()).flatten();
        let start = rescore.start.then(|| again.next()).flatten();
        let reported = rescore.reported(result, best, start);
        let tool = result.best.tool.clone();
        self.reported = Some(reported);
        match tool {
            Some(tool) => {
                self.queue.push_back(Step::Build(tool));
                Ok(())
            }
            None => self.finish(),
        }
    }

    fn finish(&mut self) -> Result<(), JobError> {
        let result = self.result()?.clone();
        let (initial, best) =
            self.reported.clone().ok_or_else(|| JobError::OutOfTurn("no report yet".into()))?;
        let design =
            self.design.clone().ok_or_else(|| JobError::OutOfTurn("no design yet".into()))?;
        self.queue.push_back(pretty("best_plan.json", &result.best.plan));
        let parameters: Vec<serde_json::Value> = result
            .names
            .iter()
            .zip(&result.best_x)
            .map(|(n, x)| serde_json::json!({ "name": n, "normalised": x }))
            .collect();
        self.queue.push_back(pretty("parameters.json", &parameters));
        self.queue.push_back(Step::Keep(Artifact {
            name: "scores.csv",
            media_type: "text/csv",
            bytes: scores_csv(&result.generations).into_bytes(),
        }));
        self.queue.push_back(Step::Keep(Artifact {
            name: "scores.svg",
            media_type: "image/svg+xml",
            bytes: scores_svg(result.initial.score.p, &result.generations).into_bytes(),
        }));
        let o = &self.options;
        let summary = Summary {
            task: self.task.name.clone(),
            method: o.method(),
            designer: design.designer,
            note: design.note,
            affordance: design.proposal.as_ref().map(|d| d.affordance),
            rationale: design.proposal.map(|d| d.rationale),
            seed: o.seed,
            population: o.population,
            generations: o.generations,
            coarse: o.coarse,
            success: best.score.success,
            initial_score: initial.score,
            best_score: best.score,
            search_initial_score: result.initial.score,
            search_best_score: result.best_evaluation.score,
            best_statuses: best.statuses,
            best_x: result.best_x,
            names: result.names,
            renders: self.renders.clone(),
        };
        self.queue.push_back(Step::Done(Box::new(summary)));
        Ok(())
    }
}

fn one(scores: Vec<Scored>) -> Result<Scored, JobError> {
    let n = scores.len();
    let mut scores = scores.into_iter();
    match (scores.next(), n) {
        (Some(s), 1) => Ok(s),
        _ => Err(JobError::OutOfTurn(format!("{n} scores for the one start"))),
    }
}
