//! The job as a state machine, driven as a driver would: in one go, and cut off before
//! every one of its steps and started again from what a store would have kept (the
//! design, the last checkpoint, the scores by key, the artifacts). Every cut run ends with
//! the summary and the files of the run that went through, and no rollout runs twice.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::collections::{BTreeMap, HashMap};

use pipeline::{
    Answer, Built, Checkpoint, DesignRecord, Evaluator, Job, JobOptions, Renders, Scored,
    Simulator, Step, Summary,
};
use tasks::TaskSpec;

/// What a store keeps across restarts.
#[derive(Default)]
struct Kept {
    design: Option<DesignRecord>,
    checkpoint: Option<Checkpoint>,
    scores: HashMap<String, Scored>,
    builds: HashMap<String, Built>,
    artifacts: BTreeMap<&'static str, Vec<u8>>,
    rollouts: usize,
    steps: Vec<&'static str>,
}

/// Drive a fresh job from `kept`: its summary, or the kind of step `cut` that it was cut
/// off before.
fn drive(
    task: &TaskSpec,
    options: &JobOptions,
    kept: &mut Kept,
    cut: usize,
) -> Result<Summary, &'static str> {
    let sim = Simulator::default();
    let mut job = Job::new(task.clone(), options.clone()).unwrap();
    let mut answer = Answer::Next;
    for n in 0.. {
        let step = job.next(answer).unwrap();
        if n == cut {
            return Err(step.kind());
        }
        kept.steps.push(step.kind());
        answer = match step {
            Step::Stage(_) => Answer::Next,
            Step::Design { method } => {
                let record = kept.design.get_or_insert_with(|| {
                    let start = pipeline::start(task, method, &sim.build).unwrap();
                    DesignRecord::offline(&start)
                });
                Answer::Design(Box::new(record.clone()))
            }
            Step::Build(tool) => {
                let key = serde_json::to_string(&tool).unwrap();
                let built = kept.builds.entry(key).or_insert_with(|| {
                    Built::of(&tool::build(&tool, &sim.meshes, &sim.build).unwrap())
                });
                Answer::Built(Ok(built.clone()))
            }
            Step::Keep(a) => {
                kept.artifacts.insert(a.name, a.bytes);
                Answer::Next
            }
            Step::Restore => Answer::Checkpoint(kept.checkpoint.clone().map(Box::new)),
            Step::Score { grid, candidates } => {
                let on = job.task_on(grid);
                let scores = candidates
                    .into_iter()
                    .map(|(key, c)| match c {
                        Err(reason) => Scored::failed(reason),
                        Ok(c) => {
                            let s = kept.scores.entry(key).or_insert_with(|| {
                                kept.rollouts += 1;
                                let evaluation = sim.evaluate(on, &c, options.seed);
                                Scored::rolled_out(evaluation, None)
                            });
                            s.clone()
                        }
                    })
                    .collect();
                Answer::Scores(scores)
            }
            Step::Record(r) => {
                kept.checkpoint = Some(r.checkpoint);
                Answer::Next
            }
            Step::Render { .. } => Answer::Rendered(Renders::Views(vec!["renders/iso.png".into()])),
            Step::Done(summary) => return Ok(*summary),
        };
    }
    unreachable!("a job of finite steps")
}

#[test]
fn a_job_cut_off_before_any_step_and_resumed_ends_as_one_that_ran_through() {
    let task = TaskSpec::builtin("reach").unwrap();
    let options = JobOptions { generations: 2, population: 2, seed: 3, ..JobOptions::default() };
    let mut through = Kept::default();
    let summary = drive(&task, &options, &mut through, usize::MAX).unwrap();
    let steps = through.steps.clone();
    // The start and two generations of two, each rolled out once.
    assert_eq!(through.rollouts, 5);
    for kind in Step::KINDS {
        assert!(steps.contains(&kind), "no {kind} step in {steps:?}");
    }
    assert_eq!(summary.renders, Renders::Views(vec!["renders/iso.png".into()]));
    assert_eq!(summary.names.len(), summary.best_x.len());
    let files: Vec<&str> = through.artifacts.keys().copied().collect();
    for want in [
        "design.json",
        "plan.json",
        "tool.stl",
        "tool.glb",
        "tool.urdf",
        "best_plan.json",
        "scores.csv",
    ] {
        assert!(files.contains(&want), "{want} in {files:?}");
    }
    let csv = String::from_utf8(through.artifacts["scores.csv"].clone()).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2, "{csv}");

    // Cut off before its k-th step, resumed from what was kept, for every k (a resumed job
    // takes fewer steps: it skips what its checkpoint holds).
    let mut kept = Kept::default();
    let mut cut_before = Vec::new();
    for cut in 0..steps.len() {
        match drive(&task, &options, &mut kept, cut) {
            Err(kind) => cut_before.push(kind),
            Ok(resumed) => assert_eq!(resumed, summary),
        }
    }
    for kind in Step::KINDS {
        assert!(cut_before.contains(&kind), "never cut before a {kind} step: {cut_before:?}");
    }
    let resumed = drive(&task, &options, &mut kept, usize::MAX).unwrap();
    assert_eq!(resumed, summary);
    let differ: Vec<&str> = through
        .artifacts
        .iter()
        // The build report holds the builder's stage timings, measured each build.
        .filter(|(name, _)| **name != "build_report.json")
        .filter(|(name, bytes)| kept.artifacts.get(*name) != Some(*bytes))
        .map(|(name, _)| *name)
        .collect();
    assert!(differ.is_empty(), "{differ:?} differ");
    assert_eq!(kept.artifacts.len(), through.artifacts.len());
    assert_eq!(kept.rollouts, through.rollouts, "no rollout ran twice");
}

#[test]
fn a_job_refuses_bad_options_by_field_and_answers_out_of_turn() {
    let task = TaskSpec::builtin("reach").unwrap();
    let bad = JobOptions { population: 1, ..JobOptions::default() };
    let e = Job::new(task.clone(), bad).unwrap_err();
    assert_eq!(e.to_string(), "options.population: must be within [2, 512], got 1");
    let bad = JobOptions { coarse: f64::NAN, ..JobOptions::default() };
    assert!(Job::new(task.clone(), bad).unwrap_err().to_string().starts_with("options.coarse: "));
    let bad = JobOptions { generations: 1001, ..JobOptions::default() };
    let e = Job::new(task.clone(), bad).unwrap_err();
    assert_eq!(e.to_string(), "options.generations: must be at most 1000, got 1001");

    let mut job = Job::new(task, JobOptions::default()).unwrap();
    assert_eq!(job.next(Answer::Next).unwrap().kind(), "stage");
    assert_eq!(job.next(Answer::Next).unwrap().kind(), "design");
    // The design step wants a design, not scores.
    let e = job.next(Answer::Scores(Vec::new())).unwrap_err();
    assert!(matches!(e, pipeline::JobError::OutOfTurn(_)), "{e}");
}

#[test]
fn a_designed_tool_that_does_not_build_fails_the_job_with_the_rule() {
    let task = TaskSpec::builtin("reach").unwrap();
    let mut job = Job::new(task.clone(), JobOptions::default()).unwrap();
    job.next(Answer::Next).unwrap();
    let Step::Design { method } = job.next(Answer::Next).unwrap() else { panic!("no design") };
    let start = pipeline::start(&task, method, &tool::BuildOptions::default()).unwrap();
    let record = DesignRecord::offline(&start);
    assert_eq!(job.next(Answer::Design(Box::new(record))).unwrap().kind(), "stage");
    assert_eq!(job.next(Answer::Next).unwrap().kind(), "build");
    let e = job.next(Answer::Built(Err("parts[1].parameters[0]: must be positive".into())));
    assert_eq!(
        e.unwrap_err().to_string(),
        "the designed tool does not build: parts[1].parameters[0]: must be positive"
    );
}
