//! The joint search end to end on a small real task: the arm pushes a box towards a pad
//! with one planned move, CMA-ES moves that move, and runs repeat bit for bit.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use pipeline::{Candidate, OptimiseOptions, Search, Simulator, optimise};
use sim::rollout::Action;
use tasks::TaskSpec;

fn task() -> TaskSpec {
    TaskSpec::from_json(
        r#"{
          "name": "push", "goal": "Push the box onto the pad.", "affordances": ["flat_press"],
          "scene": { "robot": { "model": "panda" }, "dt": 0.01, "substeps": 10, "objects": [
            { "name": "box", "shape": { "kind": "box", "size": [0.05, 0.05, 0.05] }, "pos": [0.45, 0.0, 0.025], "mass": 0.05 }
          ] },
          "tool": { "spawn": [0.3, -0.3, 0.01] },
          "metric": { "kind": "reach", "object": "box", "target": [0.6, 0.0] }
        }"#,
    )
    .unwrap()
}

fn start() -> Candidate {
    let tool =
        tool::ToolDesign::from_json(include_str!("../../../assets/tools/presser.json")).unwrap();
    // Down behind the box, then straight forwards through where it stands: the stroke the
    // search tunes (a planned move would go around the box).
    let plan = vec![
        Action::Move { pos: [0.38, 0.0, 0.1], euler: [180.0, 0.0, 0.0] },
        Action::Move { pos: [0.38, 0.0, 0.03], euler: [180.0, 0.0, 0.0] },
        Action::Line { pos: [0.5, 0.0, 0.03], euler: [180.0, 0.0, 0.0], speed: 0.1 },
    ];
    Candidate { tool: Some(tool), plan }
}

#[test]
fn the_search_space_is_centred_on_the_start_and_bounded() {
    let c = start();
    let s = Search::new(&c, false, false);
    assert_eq!(s.dimension(), s.names().len());
    assert_eq!(s.decode(&s.x0()).unwrap(), c);
    let far = s.decode(&vec![1.0; s.dimension()]).unwrap();
    let Action::Line { pos, .. } = far.plan[2] else { panic!() };
    assert!((pos[0] - 0.7).abs() < 1e-12, "{pos:?}");
    let sizes = |t: &tool::ToolDesign| {
        t.parameters()
            .iter()
            .filter(|p| p.name.starts_with("parts."))
            .map(|p| p.value)
            .collect::<Vec<_>>()
    };
    for (a, b) in sizes(far.tool.as_ref().unwrap()).iter().zip(sizes(c.tool.as_ref().unwrap())) {
        assert!((a / b - 2.0).abs() < 1e-9, "{a} vs {b}");
    }
    // The placement moves by up to 0.2 m across the floor; its height and angles stay (a
    // tool sunk into the floor cannot be taken).
    let (p0, p1) = (&c.tool.as_ref().unwrap().placement, &far.tool.as_ref().unwrap().placement);
    for k in 0..2 {
        assert!((p1.pos[k] - p0.pos[k] - 0.2).abs() < 1e-12, "{:?} vs {:?}", p1.pos, p0.pos);
    }
    assert_eq!(p1.pos[2], p0.pos[2]);
    assert_eq!(p1.euler, p0.euler);
    assert!(s.names().iter().any(|n| n == "placement.pos[1]"), "{:?}", s.names());
    assert!(!s.names().iter().any(|n| n == "placement.pos[2]"), "{:?}", s.names());
    // Anywhere in the box, the tool stays at its designed height.
    for corner in [0.0, 1.0] {
        let t = s.decode(&vec![corner; s.dimension()]).unwrap().tool.unwrap();
        assert_eq!(t.placement.pos[2], p0.pos[2]);
    }
    assert_eq!(Search::new(&c, true, false).dimension(), 9, "three moves, positions only");
    assert!(s.decode(&[0.5]).is_err());
}

#[test]
fn optimising_never_loses_the_start_and_repeats_exactly() {
    let options = OptimiseOptions {
        population: 4,
        generations: 2,
        seed: 3,
        freeze_tool: true,
        ..OptimiseOptions::default()
    };
    let run = || {
        let mut seen = Vec::new();
        let out = optimise(&task(), &start(), &Simulator::default(), &options, &mut |g, _| {
            seen.push(g.best_so_far)
        })
        .unwrap();
        (out, seen)
    };
    let (a, seen) = run();
    eprintln!("initial {:.3}, generations {:?}", a.initial.score.p, seen);
    assert!(a.initial.score.p > 0.0, "the starting push moves the box: {:?}", a.initial.score);
    assert!(a.best_evaluation.score.p > a.initial.score.p, "two generations found no better push");
    assert!(seen.windows(2).all(|w| w[1] >= w[0]));
    assert_eq!(a.generations.len(), 2);
    let (b, _) = run();
    assert_eq!(a.generations, b.generations, "the same seed gives the same scores");
    assert_eq!(a.best, b.best);
}

/// A run stopped after its first generation (its checkpoint written out as JSON and read
/// back) and resumed ends exactly where a run that never stopped does.
#[test]
fn resuming_from_a_checkpoint_gives_the_uninterrupted_result() {
    let options = OptimiseOptions {
        population: 3,
        generations: 3,
        seed: 5,
        freeze_tool: true,
        ..OptimiseOptions::default()
    };
    let mut saved = None;
    let whole = optimise(&task(), &start(), &Simulator::default(), &options, &mut |g, c| {
        if g.index == 0 {
            saved = Some(serde_json::to_string(c).unwrap());
        }
    })
    .unwrap();
    let checkpoint: pipeline::Checkpoint = serde_json::from_str(&saved.unwrap()).unwrap();
    assert_eq!(checkpoint.generations.len(), 1);
    let elsewhere = checkpoint.clone();
    let mut resumed_generations = Vec::new();
    let resumed = pipeline::resume(
        &task(),
        &start(),
        &Simulator::default(),
        &options,
        Some(checkpoint),
        &mut |g, _| resumed_generations.push(g.index),
    )
    .unwrap();
    assert_eq!(resumed_generations, [1, 2], "only the generations after the checkpoint run");
    assert_eq!(resumed.best_x, whole.best_x);
    assert_eq!(resumed.best, whole.best);
    assert_eq!(resumed.generations, whole.generations);
    assert_eq!(resumed.state, whole.state);
    // A checkpoint from another search space is refused.
    let other = OptimiseOptions { freeze_tool: false, ..options.clone() };
    let err = pipeline::resume(
        &task(),
        &start(),
        &Simulator::default(),
        &other,
        Some(elsewhere),
        &mut |_, _| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("checkpoint"), "{err}");
}

/// A made-up score from the plan's last move: the closer its x to 0.6, the better. Cheap,
/// so that many generations run in no time.
fn closeness(c: &Candidate) -> pipeline::Evaluation {
    let x = match c.plan.last() {
        Some(Action::Line { pos, .. }) => pos[0],
        _ => 0.0,
    };
    let p = 1.0 / (1.0 + 50.0 * (x - 0.6).abs());
    let score =
        tasks::Score { p, success: p > 0.9, parts: Default::default(), reason: String::new() };
    pipeline::Evaluation { score, statuses: Vec::new(), failure: None }
}

/// The step-wise optimiser scores however its caller likes (here in reverse order, as a
/// fleet might return them) and gives what `optimise` gives; started again from a
/// checkpoint between an ask and its tell, it asks the same points again.
#[test]
fn the_step_wise_optimiser_equals_optimise_and_asks_again_the_same_after_a_restart() {
    struct Closeness;
    impl pipeline::Evaluator for Closeness {
        fn evaluate(&self, _: &TaskSpec, c: &Candidate, _: u64) -> pipeline::Evaluation {
            closeness(c)
        }
    }
    let options = OptimiseOptions {
        population: 6,
        generations: 8,
        seed: 9,
        freeze_tool: true,
        ..OptimiseOptions::default()
    };
    let whole = optimise(&task(), &start(), &Closeness, &options, &mut |_, _| {}).unwrap();
    let mut o = pipeline::Optimiser::new(&start(), closeness(&start()), &options).unwrap();
    let mut saved = None;
    while !o.finished() {
        let proposals = o.ask();
        assert_eq!(proposals.len(), 6);
        if o.generations().len() == 3 {
            // Stop between this ask and its tell: from the last checkpoint, the same points.
            let checkpoint: pipeline::Checkpoint = saved.clone().unwrap();
            let mut again =
                pipeline::Optimiser::from_checkpoint(&start(), &options, checkpoint).unwrap();
            assert_eq!(again.ask(), proposals);
        }
        let mut evaluations: Vec<_> =
            proposals.iter().rev().map(|p| closeness(p.candidate.as_ref().unwrap())).collect();
        evaluations.reverse();
        let (g, checkpoint) = o.tell(proposals, evaluations).unwrap();
        assert_eq!(g.index + 1, o.generations().len());
        saved = Some(checkpoint);
    }
    assert!(o.ask().is_empty(), "nothing more to ask once finished");
    let stepped = o.finish();
    assert_eq!(stepped.generations, whole.generations);
    assert_eq!(stepped.best, whole.best);
    assert!(stepped.best_evaluation.score.p > whole.initial.score.p);
    // Told the wrong number of evaluations, it says so.
    let mut o = pipeline::Optimiser::new(&start(), closeness(&start()), &options).unwrap();
    let proposals = o.ask();
    let err = o.tell(proposals, Vec::new()).unwrap_err();
    assert_eq!(err.to_string(), "options.tell: 0 evaluations for 6 proposals");
}
