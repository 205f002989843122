//! Each metric on outcomes built by hand: the score a person would give, its parts, and 0
//! for a failed or unscorable rollout.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::collections::BTreeMap;

use glam::{DQuat, DVec3, Vec3};
use sim::rollout::{ContactEvent, PoseRecord};
use tasks::metric::Cavities;
use tasks::{MetricSpec, Outcome};

fn pose(pos: [f64; 3], q: DQuat) -> PoseRecord {
    PoseRecord { pos, quat: q.to_array() }
}

fn moved(name: &str, from: [f64; 3], to: [f64; 3], q: DQuat) -> Outcome {
    Outcome {
        initial_poses: BTreeMap::from([(name.to_string(), pose(from, DQuat::IDENTITY))]),
        final_poses: BTreeMap::from([(name.to_string(), pose(to, q))]),
        ..Outcome::default()
    }
}

/// A lattice block of particles, spacing `s`.
fn block(lo: Vec3, hi: Vec3, s: f32) -> Vec<Vec3> {
    let n = ((hi - lo) / s).round();
    let mut x = Vec::new();
    for k in 0..n.z as i32 {
        for j in 0..n.y as i32 {
            for i in 0..n.x as i32 {
                x.push(lo + (Vec3::new(i as f32, j as f32, k as f32) + 0.5) * s);
            }
        }
    }
    x
}

fn material(start: Vec<Vec3>, end: Vec<Vec3>) -> Outcome {
    Outcome {
        initial_particles: vec![start],
        final_particles: vec![end],
        particle_volumes: vec![1e-6],
        ..Outcome::default()
    }
}

fn check(metric: &str, outcome: &Outcome, expected: f64) {
    let spec: MetricSpec = serde_json::from_str(metric).unwrap();
    let score = spec.score(outcome, &());
    assert!(
        (score.p - expected).abs() < 0.02,
        "{metric}: P = {} ({score:?}), expected {expected}",
        score.p
    );
    assert_eq!(score.success, score.p > 0.8);
}

#[test]
fn rigid_metrics() {
    let reach = r#"{"kind":"reach","object":"cube","target":[0.3,0.3]}"#;
    check(reach, &moved("cube", [0.3, 0.7, 0.05], [0.3, 0.3, 0.05], DQuat::IDENTITY), 1.0);
    check(reach, &moved("cube", [0.3, 0.7, 0.05], [0.3, 0.5, 0.05], DQuat::IDENTITY), 0.5);
    check(reach, &moved("cube", [0.3, 0.7, 0.05], [0.3, 0.9, 0.05], DQuat::IDENTITY), 0.0);
    let upright = r#"{"kind":"upright","object":"phone"}"#;
    check(upright, &moved("phone", [0.0; 3], [0.0; 3], DQuat::IDENTITY), 0.0);
    check(
        upright,
        &moved("phone", [0.0; 3], [0.0; 3], DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2)),
        1.0,
    );
    check(
        upright,
        &moved("phone", [0.0; 3], [0.0; 3], DQuat::from_rotation_y(std::f64::consts::FRAC_PI_4)),
        0.5,
    );
    let lift = r#"{"kind":"lift","object":"bowl","rise":0.1,"forbidden":["bowl:inner"]}"#;
    check(lift, &moved("bowl", [0.3, 0.3, 0.05], [0.3, 0.3, 0.2], DQuat::IDENTITY), 1.0);
    check(lift, &moved("bowl", [0.3, 0.3, 0.05], [0.3, 0.3, 0.1], DQuat::IDENTITY), 0.5);
    // Any contact at all with a name forbidden whole fails.
    let mut touched = moved("bowl", [0.3, 0.3, 0.05], [0.3, 0.3, 0.2], DQuat::IDENTITY);
    touched.contacts.push(ContactEvent {
        a: "bowl".into(),
        b: "tool".into(),
        first_time: 1.0,
        on_a: Vec::new(),
        on_b: Vec::new(),
    });
    check(r#"{"kind":"lift","object":"bowl","rise":0.1,"forbidden":["bowl"]}"#, &touched, 0.0);
    let height = r#"{"kind":"height","object":"piggy","target":0.3}"#;
    check(height, &moved("piggy", [0.2, 0.2, 0.01], [0.2, 0.2, 0.15], DQuat::IDENTITY), 0.5);
    // A missing object or a failed rollout scores 0 with a reason.
    let spec: MetricSpec = serde_json::from_str(reach).unwrap();
    let score = spec.score(&Outcome::default(), &());
    assert_eq!(score.p, 0.0);
    assert!(score.reason.contains("cube"), "{}", score.reason);
    let mut failed = moved("cube", [0.3, 0.7, 0.05], [0.3, 0.3, 0.05], DQuat::IDENTITY);
    failed.failure = Some("the MPM material: a particle left the domain".into());
    let score = spec.score(&failed, &());
    assert_eq!(score.p, 0.0);
    assert!(score.reason.contains("left the domain"));
}

#[test]
fn material_metrics() {
    let dough = block(Vec3::new(0.32, -0.035, 0.005), Vec3::new(0.38, 0.035, 0.075), 0.005);
    let flatten = r#"{"kind":"flatten","target":0.03,"quantile":1.0}"#;
    let flat = block(Vec3::new(0.28, -0.06, 0.005), Vec3::new(0.42, 0.06, 0.025), 0.005);
    check(flatten, &material(dough.clone(), flat), 1.0);
    check(flatten, &material(dough.clone(), dough.clone()), 0.0);
    let half = block(Vec3::new(0.3, -0.05, 0.005), Vec3::new(0.4, 0.05, 0.05), 0.005);
    // Highest particle centre at 0.0475: (0.0475 - 0.03) / (0.0725 - 0.03) of the way.
    check(flatten, &material(dough.clone(), half), 1.0 - 0.0175 / 0.0425);

    let cut = r#"{"kind":"cut","gap":0.2,"balance":0.3,"cell":0.006}"#;
    let bar = block(Vec3::new(0.30, -0.015, 0.0), Vec3::new(0.42, 0.015, 0.03), 0.005);
    // Whole: centroids of the two halves 6 cm apart, one piece: capped at 0.5.
    check(cut, &material(bar.clone(), bar.clone()), 0.3);
    // Cut and pushed 20 cm apart: two even pieces.
    let mut apart = block(Vec3::new(0.20, -0.015, 0.0), Vec3::new(0.26, 0.015, 0.03), 0.005);
    apart.extend(block(Vec3::new(0.46, -0.015, 0.0), Vec3::new(0.52, 0.015, 0.03), 0.005));
    check(cut, &material(bar.clone(), apart.clone()), 1.0);
    // Two pieces far apart but one much smaller: capped.
    let mut uneven = block(Vec3::new(0.20, -0.015, 0.0), Vec3::new(0.22, 0.015, 0.03), 0.005);
    uneven.extend(block(Vec3::new(0.40, -0.015, 0.0), Vec3::new(0.52, 0.015, 0.03), 0.005));
    let spec: MetricSpec = serde_json::from_str(cut).unwrap();
    assert!(spec.score(&material(bar, uneven), &()).p <= 0.5);
    // Squashed into one long slab on a coarse grid, particles 1.2 cm apart (twice the
    // metric's cell): one piece, capped, though its two halves' centres are 16 cm apart.
    let slab = block(Vec3::new(0.20, -0.03, 0.0), Vec3::new(0.524, 0.03, 0.012), 0.012);
    let coarse =
        Outcome { particle_volumes: vec![0.012f64.powi(3)], ..material(slab.clone(), slab) };
    let score = spec.score(&coarse, &());
    assert_eq!(score.parts.get("pieces"), Some(&1.0), "{score:?}");
    assert!(score.p <= 0.5, "{score:?}");

    let calabash =
        r#"{"kind":"silhouette","lower":0.03,"upper":0.02,"spacing":0.045,"cell":0.005}"#;
    // Particles filling the target itself score about 1, a flat slab far less, on a fine
    // lattice (2.5 mm, finer than the metric's 5 mm cells) and on a coarse one (8 mm, a
    // 2x coarsened grid's), whose particles stand for cubes wider than a cell.
    let spec: MetricSpec = serde_json::from_str(calabash).unwrap();
    let score = |x: Vec<Vec3>, spacing: f32| {
        let outcome = Outcome {
            particle_volumes: vec![f64::from(spacing).powi(3)],
            ..material(x.clone(), x)
        };
        spec.score(&outcome, &()).p
    };
    for spacing in [0.0025f32, 0.008] {
        let mut shape = Vec::new();
        for p in block(Vec3::new(-0.048, -0.048, 0.0), Vec3::new(0.048, 0.048, 0.096), spacing) {
            let r = (p.x * p.x + p.y * p.y).sqrt();
            if (r * r + (p.z - 0.03).powi(2)) <= 0.03f32.powi(2)
                || (r * r + (p.z - 0.075).powi(2)) <= 0.02f32.powi(2)
            {
                shape.push(p);
            }
        }
        let good = score(shape, spacing);
        let slab = block(Vec3::new(-0.064, -0.064, 0.0), Vec3::new(0.064, 0.064, 0.016), spacing);
        let bad = score(slab, spacing);
        assert!(good > 0.8 && bad < 0.4, "spacing {spacing}: calabash {good}, slab {bad}");
    }
}

/// A cylinder cavity of radius 0.05 from z = 0 to 0.1 at the origin, for container metrics.
struct Cup;

impl Cavities for Cup {
    fn contains(&self, container: &str, p: DVec3) -> Option<bool> {
        (container == "cup").then(|| p.truncate().length() < 0.05 && (0.0..0.1).contains(&p.z))
    }
    fn volume(&self, container: &str) -> Option<f64> {
        (container == "cup").then_some(std::f64::consts::PI * 0.05 * 0.05 * 0.1)
    }
}

#[test]
fn container_metrics() {
    let inside = block(Vec3::new(-0.02, -0.02, 0.0), Vec3::new(0.02, 0.02, 0.04), 0.005);
    let outside = block(Vec3::new(0.2, -0.02, 0.0), Vec3::new(0.24, 0.02, 0.04), 0.005);
    let half: Vec<Vec3> = inside.iter().chain(&outside).copied().collect();
    let spec: MetricSpec = serde_json::from_str(r#"{"kind":"inside","container":"cup"}"#).unwrap();
    assert!((spec.score(&material(half.clone(), half.clone()), &Cup).p - 0.5).abs() < 1e-9);
    let missing = spec.score(&material(half.clone(), half.clone()), &());
    assert!(missing.p == 0.0 && missing.reason.contains("cup"));
    let filled: MetricSpec =
        serde_json::from_str(r#"{"kind":"filled","container":"cup"}"#).unwrap();
    let mut outcome = material(half.clone(), half);
    // 512 particles inside of 1e-6 m^3 each, in a 785 mL cup.
    outcome.particle_volumes = vec![1e-6];
    let score = filled.score(&outcome, &Cup);
    assert!((score.p - 512e-6 / (std::f64::consts::PI * 0.00025)).abs() < 1e-6, "{score:?}");
}

#[test]
fn a_bad_metric_names_the_field() {
    for (text, needle) in [
        (r#"{"kind":"reach","object":"cube"}"#, "target"),
        (r#"{"kind":"flatten","target":0.03,"quantile":1.0,"extra":1}"#, "extra"),
        (r#"{"kind":"stir"}"#, "stir"),
    ] {
        let err = serde_json::from_str::<MetricSpec>(text).unwrap_err().to_string();
        assert!(err.contains(needle), "{text}: {err}");
    }
}

/// lift_bowl's "bowl:inner": a touch inside the bowl's cavity fails the lift, one under its
/// lip outside the wall does not, wherever the bowl ended up.
#[test]
fn only_touching_the_bowls_inner_surface_is_forbidden() {
    let task = tasks::TaskSpec::builtin("lift_bowl").unwrap();
    let touch = |on_bowl: [f64; 3]| {
        let mut o = moved("bowl", [0.4, 0.25, 0.0], [0.45, 0.2, 0.12], DQuat::from_rotation_x(0.2));
        o.contacts.push(ContactEvent {
            a: "bowl".into(),
            b: "tool".into(),
            first_time: 1.0,
            on_a: vec![[0.0, 0.0, 0.2], on_bowl],
            on_b: Vec::new(),
        });
        task.metric.score(&o, &task.cavities(&o.final_poses))
    };
    // 5 cm up the middle, and 2 mm inside the wall near the top: the inner surface.
    for inside in [[0.0, 0.0, 0.05], [0.0, 0.08, 0.085]] {
        let score = touch(inside);
        assert_eq!(score.p, 0.0, "{inside:?}: {score:?}");
        assert_eq!(score.parts["forbidden_contacts"], 1.0);
    }
    // Under the lip, 9.5 cm out: outside the 8.4 cm wall.
    let score = touch([0.095, 0.0, 0.078]);
    assert_eq!(score.p, 1.0, "{score:?}");
    assert_eq!(score.parts["forbidden_contacts"], 0.0);
}
