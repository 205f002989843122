//! Rollouts of action lists: statuses with reasons, failed actions do not stop the rest,
//! contacts are reported by name, and the same inputs give bit-identical results.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use sim::{Action, SceneSpec, rollout};

fn scene() -> SceneSpec {
    SceneSpec::from_json(
        &serde_json::json!({
            "robot": { "model": "panda" },
            "objects": [
                { "name": "cube", "shape": { "kind": "box", "size": [0.05, 0.05, 0.05] }, "pos": [0.5, -0.1, 0.025], "mass": 0.1 },
                { "name": "pad", "shape": { "kind": "box", "size": [0.1, 0.1, 0.01] }, "pos": [0.45, 0.25, 0.005], "fixed": true }
            ]
        })
        .to_string(),
    )
    .unwrap()
}

fn actions() -> Vec<Action> {
    serde_json::from_value(serde_json::json!([
        { "grasp": { "obj": "cube", "euler": [180, 0, 0] } },
        { "move": { "pos": [1.2, 0.0, 0.3], "euler": [180, 0, 0] } },
        { "move": { "pos": [0.45, 0.25, 0.15], "euler": [180, 0, 0] } },
        { "move": { "pos": [0.45, 0.25, 0.065], "euler": [180, 0, 0] } },
        { "release": {} }
    ]))
    .unwrap()
}

#[test]
fn a_pick_and_place_rollout_reports_every_action_and_moves_the_cube() {
    let r = rollout(&scene(), &actions(), 0).unwrap();
    let ok: Vec<bool> = r.statuses.iter().map(|s| s.ok).collect();
    assert_eq!(ok, [true, false, true, true, true], "{:?}", r.statuses);
    assert!(r.statuses[1].reason.contains("cannot be reached"), "{}", r.statuses[1].reason);
    let cube = r.final_poses["cube"].pos;
    assert!(
        (cube[0] - 0.45).abs() < 0.04 && (cube[1] - 0.25).abs() < 0.04,
        "cube ended at {cube:?}"
    );
    assert!(cube[2] > 0.02 && cube[2] < 0.06, "the cube rests on the pad: {cube:?}");
    let touched = |a: &str, b: &str| {
        r.contacts.iter().any(|c| (c.a == a && c.b == b) || (c.a == b && c.b == a))
    };
    assert!(touched("cube", "robot:finger"), "{:?}", r.contacts);
    assert!(touched("cube", "pad"), "{:?}", r.contacts);
    assert!(r.failure.is_none());
    assert_eq!(r.trajectory.len() as f64, (r.statuses.last().unwrap().time / r.dt).round());
}

#[test]
fn the_same_rollout_twice_is_bit_identical() {
    let a = rollout(&scene(), &actions(), 3).unwrap();
    let b = rollout(&scene(), &actions(), 3).unwrap();
    let bits = |r: &sim::RolloutResult| {
        r.final_poses
            .values()
            .flat_map(|p| p.pos.iter().chain(&p.quat).map(|v| v.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a, b);
}

#[test]
fn unknown_objects_fail_the_action_not_the_rollout() {
    let actions: Vec<Action> = serde_json::from_value(serde_json::json!([
        { "grasp": { "obj": "teapot", "euler": [180, 0, 0] } },
        { "move": { "pos": [0.4, 0.0, 0.3], "euler": [180, 0, 0] } }
    ]))
    .unwrap();
    let r = rollout(&scene(), &actions, 0).unwrap();
    assert!(!r.statuses[0].ok && r.statuses[0].reason.contains("teapot"));
    assert!(r.statuses[1].ok);
}

#[test]
fn a_held_bar_pushes_a_free_box() {
    let (scene, actions) = sim::sweep::push_scene_and_actions();
    let start = scene.objects[1].pos;
    let r = rollout(&scene, &actions, 0).unwrap();
    assert!(r.statuses.iter().all(|s| s.ok), "{:?}", r.statuses);
    let end = r.final_poses["box"].pos;
    assert!(end[1] - start[1] > 0.03, "the box moved from {start:?} to {end:?}");
    assert!(
        r.contacts.iter().any(|c| (c.a == "bar" && c.b == "box") || (c.a == "box" && c.b == "bar")),
        "{:?}",
        r.contacts
    );
}

#[test]
fn the_arm_goes_around_a_wall_without_touching_it() {
    let scene = SceneSpec::from_json(
        &serde_json::json!({
            "robot": { "model": "panda" },
            "objects": [
                { "name": "wall", "shape": { "kind": "box", "size": [0.3, 0.02, 0.5] }, "pos": [0.5, 0.0, 0.25], "fixed": true }
            ]
        })
        .to_string(),
    )
    .unwrap();
    let actions: Vec<Action> = serde_json::from_value(serde_json::json!([
        { "move": { "pos": [0.5, -0.25, 0.2], "euler": [180, 0, 0] } },
        { "move": { "pos": [0.5, 0.25, 0.2], "euler": [180, 0, 0] } }
    ]))
    .unwrap();
    let r = rollout(&scene, &actions, 0).unwrap();
    assert!(r.statuses.iter().all(|s| s.ok), "{:?}", r.statuses);
    let hit: Vec<_> = r
        .contacts
        .iter()
        .filter(|c| {
            (c.a == "wall" || c.b == "wall")
                && (c.a.starts_with("robot") || c.b.starts_with("robot"))
        })
        .collect();
    assert!(hit.is_empty(), "the arm touched the wall: {hit:?}");
    // And it did get to the other side.
    let q = r.trajectory.last().unwrap();
    let tcp = robot::RobotDescription::panda().fk(q).translation;
    assert!((tcp - glam::DVec3::new(0.5, 0.25, 0.2)).length() < 0.02, "ended at {tcp}");
}

/// After the last action the world runs on for the settle time, recorded like the rest:
/// a cube let go 20 cm up is still in the air with no settle and on the ground after one.
#[test]
fn the_world_runs_on_for_the_settle_time_after_the_last_action() {
    let dropped = SceneSpec::from_json(
        &serde_json::json!({
            "robot": { "model": "panda" },
            "objects": [
                { "name": "cube", "shape": { "kind": "box", "size": [0.05, 0.05, 0.05] }, "pos": [0.5, -0.1, 0.2], "mass": 0.1 }
            ]
        })
        .to_string(),
    )
    .unwrap();
    let run = |settle: f64| {
        let mut world = sim::World::new(&dropped).unwrap();
        let r = rollout::run_actions_recording(&mut world, &[], 0, None, settle);
        (r.final_poses["cube"].pos[2], world.time, r.trajectory.len())
    };
    let (z0, t0, frames0) = run(0.0);
    let (z1, t1, frames1) = run(1.0);
    assert!((z0 - 0.2).abs() < 1e-6, "no settle: the cube is where it started, {z0}");
    assert!((z1 - 0.025).abs() < 0.005, "after 1 s the cube rests on the ground: {z1}");
    assert!((t1 - t0 - 1.0).abs() < 0.011, "ran {} s on", t1 - t0);
    assert!(frames1 > frames0, "the settle is recorded: {frames0} -> {frames1}");
}

/// A grasp keeps the trial world that held as the rollout's own instead of running the
/// same steps again; that is sound only if a fork stepped on is the original stepped on,
/// to the bit, and its record continues the original's.
#[test]
fn a_fork_stepped_and_taken_on_is_the_world_stepped_on_and_its_record_continues() {
    let start = |world: &mut sim::World| {
        world.recorder = Some(rollout::Recorder::default());
        world.set_finger_targets(0.0);
        world.set_arm_targets(&[0.3, 0.4, 0.0, -1.8, 0.0, 2.2, 0.8]);
    };
    let mut through = sim::World::new(&scene()).unwrap();
    start(&mut through);
    for _ in 0..120 {
        through.step();
    }
    let mut split = sim::World::new(&scene()).unwrap();
    start(&mut split);
    for _ in 0..60 {
        split.step();
    }
    let mut trial = split.fork_recording();
    for _ in 0..60 {
        trial.step();
    }
    split.take_on(trial);
    assert_eq!(rollout::pose_records(&through), rollout::pose_records(&split));
    assert_eq!(through.time, split.time);
    let (a, b) = (through.recorder.take().unwrap(), split.recorder.take().unwrap());
    assert_eq!(a.trajectory.len(), 120);
    assert_eq!(a.trajectory, b.trajectory);
    assert_eq!(a.contacts, b.contacts);
    assert!(a.contacts.keys().any(|(x, y)| x == "cube" && y == "ground"), "{:?}", a.contacts);
}

/// Where a pair touched is every point that pushed: a cube settled on the ground is held up
/// at its four bottom corners, and each point kept lies on the touching faces (the cube's
/// bottom, in its own frame; the ground's top, in the world's).
#[test]
fn a_cube_resting_on_the_ground_is_touched_at_its_bottom_corners() {
    let dropped = SceneSpec::from_json(
        &serde_json::json!({
            "objects": [
                { "name": "cube", "shape": { "kind": "box", "size": [0.05, 0.05, 0.05] }, "pos": [0.5, -0.1, 0.03], "mass": 0.1 }
            ]
        })
        .to_string(),
    )
    .unwrap();
    let mut world = sim::World::new(&dropped).unwrap();
    let r = rollout::run_actions_recording(&mut world, &[], 0, None, 1.0);
    let touch = r
        .contacts
        .iter()
        .find(|c| c.a == "cube" && c.b == "ground")
        .unwrap_or_else(|| panic!("{:?}", r.contacts));
    for p in &touch.on_a {
        assert!((p[2] + 0.025).abs() < 0.003, "a point off the cube's bottom: {p:?}");
    }
    for p in &touch.on_b {
        assert!(p[2].abs() < 0.003, "a point off the ground: {p:?}");
    }
    let corners = touch
        .on_a
        .iter()
        .filter(|p| (p[0].abs() - 0.025).abs() < 0.003 && (p[1].abs() - 0.025).abs() < 0.003)
        .count();
    assert!(corners >= 4, "touched at {:?}", touch.on_a);
}

/// A body of convex pieces (a presser, as a tool is built) dropped onto the ground is seen
/// touching it under its board, at several points: rapier solves such a pair through
/// clusters of its pieces' manifolds, and it is the clusters that hold the impulses.
#[test]
fn a_body_of_convex_pieces_on_the_ground_is_touched_under_its_board() {
    let spec = serde_json::json!({
        "objects": [
            { "name": "presser", "shape": { "kind": "mesh", "mesh": "presser" }, "pos": [0.5, -0.1, 0.05], "mass": 0.25 }
        ]
    });
    let path = format!("{}/../../assets/tools/presser.json", env!("CARGO_MANIFEST_DIR"));
    let design = tool::ToolDesign::from_json(&std::fs::read_to_string(path).unwrap()).unwrap();
    let built = tool::build(&design, &tool::NoMeshSource, &tool::BuildOptions::default()).unwrap();
    let spec = SceneSpec::from_json(&spec.to_string()).unwrap();
    let mut world =
        sim::World::with_meshes(&spec, &|_: &str| Some(built.mesh.clone().into())).unwrap();
    let r = rollout::run_actions_recording(&mut world, &[], 0, None, 1.0);
    let touch = r
        .contacts
        .iter()
        .find(|c| c.a == "ground" && c.b == "presser")
        .unwrap_or_else(|| panic!("{:?}", r.contacts));
    // Where the presser was touched, in its own frame: under its 12 cm board (1 cm thick,
    // about its origin), not up its handle.
    for p in &touch.on_b {
        let under = p[0].abs() < 0.065 && p[1].abs() < 0.065 && p[2] < 0.02;
        assert!(under, "a point off the board: {p:?}");
    }
    let quadrants: std::collections::BTreeSet<(bool, bool)> =
        touch.on_b.iter().map(|p| (p[0] > 0.0, p[1] > 0.0)).collect();
    assert!(quadrants.len() >= 3, "touched at {:?}", touch.on_b);
}

/// A world of `objects` stepped as the dough and water tasks are: 2 ms control steps of
/// two 1 ms rapier steps.
fn world_at_millisecond_steps(objects: serde_json::Value) -> sim::World {
    let spec = serde_json::json!({ "dt": 0.002, "substeps": 2, "objects": objects });
    sim::World::new(&SceneSpec::from_json(&spec.to_string()).unwrap()).unwrap()
}

/// At millisecond steps a body closes a couple of millimetres a step at most, so a box
/// resting 6 mm from a wall gets no speculative contact with it: rapier's default keeps
/// every pair within 2 cm in the solver, which put 2,516 contacts (45 touching) between a
/// funnel's spout and a bottle's neck.
#[test]
fn a_box_beside_a_wall_at_millisecond_steps_carries_no_contact_with_it() {
    let mut world = world_at_millisecond_steps(serde_json::json!([
        { "name": "wall", "shape": { "kind": "box", "size": [0.01, 0.2, 0.1] }, "pos": [0.5, 0.0, 0.05], "fixed": true },
        { "name": "cube", "shape": { "kind": "box", "size": [0.04, 0.04, 0.04] }, "pos": [0.531, 0.0, 0.02], "mass": 0.1 }
    ]));
    for _ in 0..100 {
        world.step();
    }
    let contacts = |a: &str, b: &str| -> usize {
        world
            .physics
            .narrow_phase
            .contact_pairs()
            .filter(|p| {
                let owners = [world.collider_owner(p.collider1), world.collider_owner(p.collider2)];
                owners.contains(&a.to_string()) && owners.contains(&b.to_string())
            })
            .map(|p| {
                p.solver_manifolds().iter().map(|m| m.data.solver_contacts.len()).sum::<usize>()
            })
            .sum()
    };
    assert!(contacts("cube", "ground") >= 4, "the cube does not rest on the ground");
    assert_eq!(contacts("cube", "wall"), 0, "speculative contacts across a 6 mm gap");
    let x = world.object_pose("cube").unwrap().translation.x;
    assert!((x - 0.531).abs() < 1e-3, "the cube moved to x {x}");
}

/// Falling 18 cm, a box meets a 6 mm fixed plate at 1.9 m/s, about the closing speed the
/// speculative contacts are kept for at millisecond steps: it stops on the plate.
#[test]
fn a_box_dropped_onto_a_thin_plate_at_millisecond_steps_stops_on_it() {
    let mut world = world_at_millisecond_steps(serde_json::json!([
        { "name": "plate", "shape": { "kind": "box", "size": [0.2, 0.2, 0.006] }, "pos": [0.5, 0.0, 0.1], "fixed": true },
        { "name": "cube", "shape": { "kind": "box", "size": [0.03, 0.03, 0.03] }, "pos": [0.5, 0.0, 0.3], "mass": 0.1 }
    ]));
    for _ in 0..500 {
        world.step();
    }
    let z = world.object_pose("cube").unwrap().translation.z;
    // The plate's top is at 0.103 m, the cube's centre 15 mm above it at rest.
    assert!((z - 0.118).abs() < 1.5e-3, "the cube's centre is at z {z}");
}
