//! The simulated Panda: starts where its kinematics say, holds and tracks joint targets
//! under gravity with its own gains and torque limits, and runs deterministically.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use sim::{SceneSpec, World};

fn scene(extra: serde_json::Value) -> SceneSpec {
    let mut v = serde_json::json!({ "robot": { "model": "panda" } });
    if let (Some(o), Some(e)) = (v.as_object_mut(), extra.as_object()) {
        o.extend(e.clone());
    }
    SceneSpec::from_json(&v.to_string()).unwrap()
}

fn run(world: &mut World, seconds: f64) {
    let steps = (seconds / world.dt()).round() as usize;
    for _ in 0..steps {
        world.step();
    }
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn the_arm_starts_where_its_kinematics_say() {
    let q0 = [0.3, -0.4, 0.2, -2.0, 0.1, 1.7, 0.5];
    let world = World::new(&scene(serde_json::json!({ "robot": { "initial": q0 } }))).unwrap();
    assert!(max_abs_diff(&world.arm_positions(), &q0) < 1e-5, "{:?}", world.arm_positions());
    let fk = world.arm.as_ref().unwrap().description.fk(&q0);
    let tcp = world.tcp_pose().unwrap();
    assert!(
        (tcp.translation - fk.translation).length() < 1e-4,
        "{} vs {}",
        tcp.translation,
        fk.translation
    );
    let f = world.finger_positions();
    assert!((f[0] - 0.04).abs() < 1e-6 && (f[1] - 0.04).abs() < 1e-6, "{f:?}");
}

#[test]
fn the_arm_holds_its_rest_pose_under_gravity() {
    let mut world = World::new(&scene(serde_json::json!({}))).unwrap();
    let rest = world.arm.as_ref().unwrap().description.rest.clone();
    world.set_arm_targets(&rest);
    run(&mut world, 2.0);
    let q = world.arm_positions();
    assert!(max_abs_diff(&q, &rest) < 0.02, "sagged to {q:?}");
}

#[test]
fn the_arm_tracks_a_new_target() {
    let mut world = World::new(&scene(serde_json::json!({}))).unwrap();
    let target = [0.5, -0.2, -0.3, -1.8, 0.4, 2.0, 0.0];
    world.set_arm_targets(&target);
    run(&mut world, 3.0);
    let q = world.arm_positions();
    assert!(max_abs_diff(&q, &target) < 0.03, "reached {q:?}");
}

#[test]
fn the_fingers_close_and_open_on_command() {
    let mut world = World::new(&scene(serde_json::json!({}))).unwrap();
    world.set_finger_targets(0.01);
    run(&mut world, 1.0);
    let f = world.finger_positions();
    assert!((f[0] - 0.01).abs() < 2e-3 && (f[1] - 0.01).abs() < 2e-3, "{f:?}");
    world.set_finger_targets(0.04);
    run(&mut world, 1.0);
    assert!(world.finger_positions()[0] > 0.035);
}

#[test]
fn a_dropped_box_comes_to_rest_on_the_ground() {
    let mut world = World::new(&scene(serde_json::json!({
        "objects": [{ "name": "box", "shape": { "kind": "box", "size": [0.04, 0.04, 0.04] }, "pos": [0.6, 0.3, 0.3] }]
    })))
    .unwrap();
    run(&mut world, 1.5);
    let z = world.object_pose("box").unwrap().translation.z;
    assert!((z - 0.02).abs() < 2e-3, "box at z = {z}");
    assert!(world.blown_up().is_none());
}

/// The final arm angles and box poses after the benchmark's sweep.
fn sweep(steps: usize) -> (Vec<f64>, Vec<[f32; 7]>) {
    let world = sim::sweep::run_sweep(4, 0.01, steps);
    let poses = (0..4)
        .map(|i| {
            let h = world.object(&format!("box{i}")).unwrap();
            let p = world.physics.bodies[h].position();
            [
                p.translation.x,
                p.translation.y,
                p.translation.z,
                p.rotation.x,
                p.rotation.y,
                p.rotation.z,
                p.rotation.w,
            ]
        })
        .collect();
    (world.arm_positions(), poses)
}

#[test]
fn the_same_rollout_gives_bit_identical_results() {
    let (q1, p1) = sweep(400);
    let (q2, p2) = sweep(400);
    assert_eq!(
        q1.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        q2.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(p1, p2);
    assert!(p1.iter().all(|p| p.iter().all(|v| v.is_finite())));
}

/// Boxes dropped onto each other and the arm's hand: contacts, friction and sliding.
fn pile(steps: usize) -> Vec<[u32; 7]> {
    let objects: Vec<serde_json::Value> = (0..6)
        .map(|i| {
            let x = 0.45 + 0.013 * i as f64;
            serde_json::json!({ "name": format!("b{i}"), "shape": { "kind": "box", "size": [0.05, 0.04, 0.03] },
                "pos": [x, 0.01 * (i % 2) as f64, 0.05 + 0.06 * i as f64], "euler": [0, 0, 17.0 * i as f64], "mass": 0.05 })
        })
        .collect();
    let mut world = World::new(&scene(serde_json::json!({ "objects": objects }))).unwrap();
    for k in 0..steps {
        world.set_arm_targets(&sim::sweep::sweep_target(k, world.dt()));
        world.step();
    }
    (0..6)
        .map(|i| {
            let p = world.physics.bodies[world.object(&format!("b{i}")).unwrap()].position();
            [
                p.translation.x,
                p.translation.y,
                p.translation.z,
                p.rotation.x,
                p.rotation.y,
                p.rotation.z,
                p.rotation.w,
            ]
            .map(f32::to_bits)
        })
        .collect()
}

#[test]
fn a_pile_of_colliding_boxes_lands_the_same_way_twice() {
    let (a, b) = (pile(300), pile(300));
    assert_eq!(a, b);
    // They did collide: the pile spread over more than one box height.
    let heights: Vec<f32> = a.iter().map(|p| f32::from_bits(p[2])).collect();
    assert!(heights.iter().any(|z| *z > 0.04) || heights.iter().any(|z| *z < 0.02), "{heights:?}");
}

#[test]
fn bad_scenes_name_the_field() {
    for (text, needle) in [
        (r#"{"dt": 0.5}"#, "dt"),
        (
            r#"{"objects": [{"name": "a", "shape": {"kind": "box", "size": [0.1, 0.1, -1]}, "pos": [0,0,0]}]}"#,
            "objects[0].shape",
        ),
        (
            r#"{"objects": [{"name": "a", "shape": {"kind": "ball", "radius": 0.1}, "pos": [0,0,0], "mass": 0}]}"#,
            "objects[0].mass",
        ),
        (r#"{"robot": {"model": "ur5"}}"#, "robot.model"),
        (r#"{"robot": {"initial": [0, 0]}}"#, "robot.initial"),
        (r#"{"gravity": 1}"#, "unknown field `gravity`"),
    ] {
        let e = SceneSpec::from_json(text).unwrap_err().to_string();
        assert!(e.contains(needle), "{needle}: {e}");
    }
}

#[test]
fn a_cylinder_stands_on_its_end_and_a_ball_rolls_to_rest() {
    let mut world = World::new(&scene(serde_json::json!({
        "objects": [
            { "name": "can", "shape": { "kind": "cylinder", "radius": 0.03, "height": 0.1 }, "pos": [0.6, -0.3, 0.06] },
            { "name": "ball", "shape": { "kind": "ball", "radius": 0.02 }, "pos": [0.6, 0.3, 0.1] }
        ]
    })))
    .unwrap();
    run(&mut world, 1.5);
    let can = world.object_pose("can").unwrap().translation;
    assert!((can.z - 0.05).abs() < 3e-3, "the can's axis is Z: centre at {can}");
    assert!((world.object_pose("ball").unwrap().translation.z - 0.02).abs() < 2e-3);
}

#[test]
fn a_body_that_leaves_the_scene_is_reported() {
    let mut world = World::new(&scene(serde_json::json!({
        "objects": [{ "name": "box", "shape": { "kind": "box", "size": [0.04, 0.04, 0.04] }, "pos": [0.6, 0.3, 0.3] }]
    })))
    .unwrap();
    assert!(world.blown_up().is_none());
    let h = world.object("box").unwrap();
    world.physics.bodies[h].set_translation(rapier3d::prelude::Vector::new(1e4, 0.0, 0.0), true);
    assert_eq!(world.blown_up().as_deref(), Some("box"));
}
