//! CMA-ES finds the optimum of the standard test functions: sphere, Rosenbrock, an
//! optimum on a bound, and a function that is NaN over part of the space.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use cmaes::{Cmaes, Options, StopReason};

/// Runs to the first stopping rule; returns the optimiser and why it stopped.
fn minimise(options: Options, f: impl Fn(&[f64]) -> f64) -> (Cmaes, StopReason) {
    let mut es = Cmaes::new(options).unwrap();
    loop {
        if let Some(reason) = es.stop() {
            return (es, reason);
        }
        let fs: Vec<f64> = es.ask().iter().map(|x| f(x)).collect();
        es.tell(&fs).unwrap();
    }
}

fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2).map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2)).sum()
}

#[test]
fn sphere_in_ten_dimensions_converges() {
    let options = Options {
        x0: vec![1.0; 10],
        sigma0: 0.5,
        max_generations: 1000,
        tol_fun: 1e-10,
        seed: 1,
        ..Options::default()
    };
    let (es, reason) = minimise(options, sphere);
    let best = es.best().unwrap();
    println!("sphere 10-D: {reason:?} after {} generations, f = {:e}", es.generation(), best.f);
    assert_eq!(reason, StopReason::TolFun);
    assert!(best.f < 1e-8, "f = {}", best.f);
    // CMA-ES is linear on the sphere: about 10^1 generations per decade here.
    assert!(es.generation() < 250, "{} generations", es.generation());
}

#[test]
fn rosenbrock_in_five_dimensions_reaches_the_optimum() {
    let options = Options {
        x0: vec![0.0; 5],
        sigma0: 0.5,
        max_generations: 2000,
        tol_fun: 1e-14,
        seed: 3,
        ..Options::default()
    };
    let (es, reason) = minimise(options, rosenbrock);
    let best = es.best().unwrap();
    println!("rosenbrock 5-D: {reason:?} after {} generations, f = {:e}", es.generation(), best.f);
    assert_ne!(reason, StopReason::MaxGenerations);
    for (i, x) in best.x.iter().enumerate() {
        assert!((x - 1.0).abs() < 1e-5, "x[{i}] = {x}");
    }
}

#[test]
fn an_optimum_on_a_bound_is_reached_on_the_bound() {
    // sum (x_i + 1)^2 over [0, 2]^5: the unconstrained optimum is at -1, outside; the
    // constrained one at the lower wall, x = 0, f = 5.
    let options = Options {
        x0: vec![1.0; 5],
        sigma0: 0.6,
        bounds: Some(vec![(0.0, 2.0); 5]),
        max_generations: 500,
        seed: 5,
        ..Options::default()
    };
    let (es, reason) = minimise(options, |x| x.iter().map(|v| (v + 1.0).powi(2)).sum());
    let best = es.best().unwrap();
    println!(
        "bound optimum 5-D: {reason:?} after {} generations, f = {}, x = {:?}, mean = {:?}",
        es.generation(),
        best.f,
        best.x,
        es.mean()
    );
    assert_ne!(reason, StopReason::MaxGenerations);
    assert!(best.f - 5.0 < 1e-10, "f = {}", best.f);
    assert!(best.x.iter().all(|&v| (0.0..1e-10).contains(&v)), "x = {:?}", best.x);
    // The distribution itself has converged onto the wall, not stalled near it.
    assert!(es.mean().iter().all(|m| m.abs() < 1e-6), "mean = {:?}", es.mean());
}

#[test]
fn an_optimum_inside_the_box_is_unaffected_by_the_bounds() {
    let options = Options {
        x0: vec![0.9, 0.1, 0.5],
        sigma0: 0.3,
        bounds: Some(vec![(0.0, 1.0); 3]),
        max_generations: 500,
        seed: 2,
        ..Options::default()
    };
    let target = [0.3, 0.7, 0.999];
    let (es, reason) =
        minimise(options, |x| x.iter().zip(&target).map(|(v, t)| (v - t).powi(2)).sum());
    let best = es.best().unwrap();
    println!("interior optimum 3-D: {reason:?} after {} generations", es.generation());
    for (x, t) in best.x.iter().zip(&target) {
        assert!((x - t).abs() < 1e-6, "x = {:?}", best.x);
    }
}

#[test]
fn a_corner_optimum_of_a_one_sided_slope_is_reached() {
    // A linear function: without the penalty the mean would run off outside the box.
    let options = Options {
        x0: vec![0.5; 4],
        bounds: Some(vec![(0.0, 1.0); 4]),
        max_generations: 400,
        seed: 9,
        ..Options::default()
    };
    let (es, reason) = minimise(options, |x| -x.iter().sum::<f64>());
    println!("linear to a corner 4-D: {reason:?} after {} generations", es.generation());
    assert_eq!(es.best().unwrap().x, vec![1.0; 4]);
    assert!(es.mean().iter().all(|m| (m - 1.0).abs() < 1e-6), "mean = {:?}", es.mean());
}

#[test]
fn nan_and_infinite_values_rank_last_and_never_poison_the_state() {
    // The sphere around 1, undefined (NaN) wherever x[0] < 0.5 and -inf at x[1] > 3: the
    // optimiser must treat both as worst and still find the optimum.
    let f = |x: &[f64]| {
        if x[0] < 0.5 {
            f64::NAN
        } else if x[1] > 3.0 {
            f64::NEG_INFINITY
        } else {
            x.iter().map(|v| (v - 1.0).powi(2)).sum()
        }
    };
    let options = Options {
        x0: vec![2.0; 4],
        sigma0: 1.0,
        max_generations: 400,
        seed: 4,
        ..Options::default()
    };
    let (es, reason) = minimise(options, f);
    let best = es.best().unwrap();
    println!("sphere with NaN half-space 4-D: {reason:?} after {} generations", es.generation());
    assert!(best.f.is_finite() && best.f < 1e-10, "f = {}", best.f);
    assert!(es.sigma().is_finite() && es.mean().iter().all(|m| m.is_finite()));
    assert!(es.covariance().iter().all(|c| c.is_finite()));
    serde_json::to_string(&es.state()).unwrap();
}

#[test]
fn a_generation_with_no_finite_value_moves_nothing() {
    let mut es = Cmaes::new(Options { x0: vec![0.2, 0.4], ..Options::default() }).unwrap();
    let before = (es.mean().to_vec(), es.sigma(), es.covariance().to_vec());
    let xs = es.ask();
    es.tell(&vec![f64::NAN; xs.len()]).unwrap();
    assert_eq!(es.generation(), 1);
    assert_eq!(es.evaluations(), 20);
    assert!(es.best().is_none());
    assert_eq!((es.mean().to_vec(), es.sigma(), es.covariance().to_vec()), before);
    // The next generation samples afresh.
    assert_ne!(es.ask(), xs);
}

#[test]
fn asking_twice_gives_the_same_candidates_inside_the_bounds() {
    let mut es = Cmaes::new(Options {
        x0: vec![0.0, 1.0, 0.5],
        sigma0: 5.0,
        bounds: Some(vec![(0.0, 1.0); 3]),
        ..Options::default()
    })
    .unwrap();
    let xs = es.ask();
    assert_eq!(xs.len(), 20);
    assert_eq!(es.ask(), xs);
    assert!(xs.iter().flatten().all(|v| (0.0..=1.0).contains(v)));
}

#[test]
fn the_defaults_are_the_papers_budget() {
    let (es, reason) = minimise(Options { x0: vec![0.5; 3], ..Options::default() }, sphere);
    assert_eq!(reason, StopReason::MaxGenerations);
    assert_eq!(es.generation(), 50);
    assert_eq!(es.evaluations(), 50 * 20);
}
