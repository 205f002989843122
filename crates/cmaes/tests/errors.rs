//! Bad options, bad calls and edited states come back as errors naming the field and the
//! rule, never as panics.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use cmaes::{Cmaes, CmaesError, Options};

fn good() -> Options {
    Options { x0: vec![0.5, 0.5], bounds: Some(vec![(0.0, 1.0); 2]), ..Options::default() }
}

/// Starts a run with `good()` changed by `edit` and expects `field` to break `rule`.
fn check(edit: impl FnOnce(&mut Options), field: &str, rule: &'static str) {
    let mut options = good();
    edit(&mut options);
    let err = Cmaes::new(options).unwrap_err();
    assert_eq!(err, CmaesError::Invalid { field: field.to_owned(), rule });
    assert_eq!(err.to_string(), format!("invalid {field}: {rule}"));
}

#[test]
fn bad_options_name_the_field_and_the_rule() {
    check(|o| o.x0.clear(), "x0", "must not be empty");
    check(|o| o.x0[1] = f64::NAN, "x0[1]", "must be finite");
    check(|o| o.x0[0] = f64::INFINITY, "x0[0]", "must be finite");
    check(|o| o.sigma0 = 0.0, "sigma0", "must be finite and positive");
    check(|o| o.sigma0 = -0.3, "sigma0", "must be finite and positive");
    check(|o| o.sigma0 = f64::NAN, "sigma0", "must be finite and positive");
    check(|o| o.population = 1, "population", "must be at least 2");
    check(|o| o.population = 0, "population", "must be at least 2");
    check(|o| o.tol_fun = -1.0, "tol_fun", "must be finite and non-negative");
    check(|o| o.tol_x = f64::NAN, "tol_x", "must be finite and non-negative");
    check(
        |o| o.bounds = Some(vec![(0.0, 1.0)]),
        "bounds",
        "must have one (lower, upper) pair per coordinate of x0",
    );
    check(
        |o| o.bounds = Some(vec![(0.0, 1.0), (1.0, 0.0)]),
        "bounds[1]",
        "lower must not exceed upper",
    );
    check(
        |o| o.bounds = Some(vec![(f64::NEG_INFINITY, 1.0), (0.0, 1.0)]),
        "bounds[0]",
        "must be finite",
    );
    check(|o| o.bounds = Some(vec![(0.0, 1.0), (0.0, f64::NAN)]), "bounds[1]", "must be finite");
    check(|o| o.x0[1] = 1.5, "x0[1]", "must lie within bounds");
    check(|o| o.x0[0] = -1e-9, "x0[0]", "must lie within bounds");
}

#[test]
fn edge_options_are_accepted() {
    let accepted = [
        Options { population: 2, ..good() },
        Options { bounds: Some(vec![(0.5, 0.5), (0.0, 1.0)]), ..good() },
        Options { x0: vec![0.0, 1.0], ..good() },
        Options { bounds: None, x0: vec![1e300], ..good() },
    ];
    for options in accepted {
        let mut es = Cmaes::new(options.clone()).unwrap();
        let xs = es.ask();
        es.tell(&vec![1.0; xs.len()]).unwrap();
        assert!(es.mean().iter().all(|m| m.is_finite()), "{options:?}");
    }
}

#[test]
fn tell_refuses_the_wrong_count_and_a_tell_without_ask() {
    let mut es = Cmaes::new(good()).unwrap();
    assert_eq!(es.tell(&[1.0; 20]), Err(CmaesError::TellWithoutAsk));
    let xs = es.ask();
    let err = es.tell(&[1.0; 19]).unwrap_err();
    assert_eq!(err, CmaesError::WrongFitnessCount { expected: 20, got: 19 });
    assert_eq!(err.to_string(), "tell got 19 fitness values for 20 candidates");
    // The generation is still waiting for its values.
    assert_eq!(es.ask(), xs);
    es.tell(&[1.0; 20]).unwrap();
    assert_eq!(es.generation(), 1);
}

/// Resumes from a state whose JSON was changed by `edit` and expects `field` to break `rule`.
fn check_state(edit: impl FnOnce(&mut serde_json::Value), field: &str, rule: &str) {
    let mut es = Cmaes::new(good()).unwrap();
    let xs = es.ask();
    es.tell(&xs.iter().map(|x| x[0] + x[1]).collect::<Vec<_>>()).unwrap();
    es.ask();
    let mut json = serde_json::to_value(es.state()).unwrap();
    edit(&mut json);
    let state = serde_json::from_value(json).unwrap();
    let err = Cmaes::from_state(state).unwrap_err();
    assert_eq!(err.to_string(), format!("invalid {field}: {rule}"));
}

#[test]
fn edited_states_are_refused_naming_the_field() {
    use serde_json::json;
    check_state(|s| s["sigma"] = json!(-1.0), "state.sigma", "must be finite and positive");
    check_state(|s| s["mean"] = json!([0.5]), "state.mean", "has the wrong length for x0");
    check_state(|s| s["cov"][1] = json!(0.25), "state.cov", "must be symmetric");
    check_state(|s| s["scales"][0] = json!(0.0), "state.scales[0]", "must be positive");
    check_state(|s| s["p_c"] = json!([0.0, 0.0, 0.0]), "state.p_c", "has the wrong length for x0");
    check_state(
        |s| s["eigen_generation"] = json!(5),
        "state.eigen_generation",
        "must not exceed generation",
    );
    check_state(|s| s["rng"]["s"] = json!([0, 0, 0, 0]), "state.rng", "must not be all zero");
    check_state(
        |s| s["pending"] = json!([[0.0, 0.0]]),
        "state.pending",
        "must hold one vector per candidate",
    );
    check_state(|s| s["options"]["population"] = json!(1), "population", "must be at least 2");
    check_state(
        |s| s["options"]["x0"] = json!([0.5]),
        "bounds",
        "must have one (lower, upper) pair per coordinate of x0",
    );
}
