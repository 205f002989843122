//! A run is a function of its options: the same seed gives the same run, another seed a
//! different one, and a run stopped after any generation, written to JSON and read back,
//! continues bit for bit as if it had never stopped.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use cmaes::{Cmaes, Options, State};

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2).map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2)).sum()
}

fn options(seed: u64) -> Options {
    Options {
        x0: vec![0.2, 0.8, 0.5, 0.1],
        sigma0: 0.3,
        bounds: Some(vec![(0.0, 1.0); 4]),
        max_generations: 30,
        seed,
        ..Options::default()
    }
}

/// Every candidate asked for, as bits, until the run stops.
fn run_to_end(es: &mut Cmaes) -> Vec<Vec<u64>> {
    let mut asked = Vec::new();
    while es.stop().is_none() {
        let xs = es.ask();
        asked.extend(xs.iter().map(|x| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>()));
        let fs: Vec<f64> = xs.iter().map(|x| rosenbrock(x)).collect();
        es.tell(&fs).unwrap();
    }
    asked
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn through_json(state: &State) -> State {
    serde_json::from_str(&serde_json::to_string_pretty(state).unwrap()).unwrap()
}

#[test]
fn resuming_from_a_json_checkpoint_after_generation_seven_is_bit_identical() {
    let mut whole = Cmaes::new(options(11)).unwrap();
    let asked_whole = run_to_end(&mut whole);

    let mut first = Cmaes::new(options(11)).unwrap();
    let mut asked_split = Vec::new();
    for _ in 0..7 {
        let xs = first.ask();
        asked_split.extend(xs.iter().map(|x| bits(x)));
        first.tell(&xs.iter().map(|x| rosenbrock(x)).collect::<Vec<_>>()).unwrap();
    }
    let json = serde_json::to_string(&first.state()).unwrap();
    drop(first);
    let mut resumed = Cmaes::from_state(serde_json::from_str(&json).unwrap()).unwrap();
    assert_eq!(resumed.generation(), 7);
    asked_split.extend(run_to_end(&mut resumed));

    assert_eq!(asked_split, asked_whole);
    assert_eq!(bits(resumed.mean()), bits(whole.mean()));
    assert_eq!(resumed.sigma().to_bits(), whole.sigma().to_bits());
    assert_eq!(bits(&resumed.best().unwrap().x), bits(&whole.best().unwrap().x));
    assert_eq!(resumed.state(), whole.state());
    assert_eq!(resumed.generation(), 30);
}

#[test]
fn a_checkpoint_between_ask_and_tell_resumes_the_same_candidates() {
    let mut es = Cmaes::new(options(12)).unwrap();
    for _ in 0..3 {
        let xs = es.ask();
        es.tell(&xs.iter().map(|x| rosenbrock(x)).collect::<Vec<_>>()).unwrap();
    }
    let asked = es.ask();
    let mut resumed = Cmaes::from_state(through_json(&es.state())).unwrap();
    assert_eq!(resumed.ask(), asked);
    assert_eq!(run_to_end(&mut resumed), run_to_end(&mut es));
}

#[test]
fn every_generation_round_trips_through_json_exactly() {
    let mut es = Cmaes::new(options(13)).unwrap();
    while es.stop().is_none() {
        let state = es.state();
        assert_eq!(through_json(&state), state, "generation {}", es.generation());
        let xs = es.ask();
        es.tell(&xs.iter().map(|x| rosenbrock(x)).collect::<Vec<_>>()).unwrap();
    }
}

#[test]
fn the_same_seed_gives_the_same_run_and_another_seed_a_different_one() {
    let (mut a, mut b, mut c) = (
        Cmaes::new(options(1)).unwrap(),
        Cmaes::new(options(1)).unwrap(),
        Cmaes::new(options(2)).unwrap(),
    );
    let (ra, rb, rc) = (run_to_end(&mut a), run_to_end(&mut b), run_to_end(&mut c));
    assert_eq!(ra, rb);
    assert_eq!(a.state(), b.state());
    assert_ne!(ra[0], rc[0]);
    assert_ne!(bits(a.mean()), bits(c.mean()));
}
