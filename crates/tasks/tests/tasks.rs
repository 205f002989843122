//! The nine task files: they parse and check, their scenes build into worlds with their
//! assets and a tool, the reach cube is provably out of the arm's reach, the water starts
//! in its container, and bad task files are refused with the field and the rule.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use glam::{DAffine3, DQuat, DVec3};
use tasks::TaskSpec;
use tasks::metric::Cavities;
use tasks::task::{BUILTIN, TOOL};

/// A stand-in tool: a 4 x 4 x 20 cm bar.
fn bar() -> geometry::Mesh {
    geometry::primitives::Primitive::Cube { size: [0.04, 0.04, 0.2] }.mesh(1)
}

fn world(task: &TaskSpec) -> sim::World {
    let lookup = |name: &str| if name == TOOL { Some(bar().into()) } else { task.scene_mesh(name) };
    sim::World::with_meshes(&task.scene_with_tool(None, None), &lookup).unwrap()
}

#[test]
fn the_nine_tasks_load_and_build() {
    for name in BUILTIN {
        let task = TaskSpec::builtin(name).unwrap();
        assert_eq!(task.name, name);
        let mut w = world(&task);
        assert!(w.object(TOOL).is_some(), "{name}: no tool in the scene");
        for o in &task.scene.objects {
            assert!(w.object(&o.name).is_some(), "{name}: no {}", o.name);
        }
        // A few control steps at rest: nothing blows up, nothing falls through the ground.
        for _ in 0..5 {
            w.step();
        }
        assert!(w.blown_up().is_none(), "{name}: {:?}", w.blown_up());
        if let Some(m) = &w.mpm {
            assert!(m.sets.iter().all(|s| !s.is_empty()), "{name}: an empty MPM body");
        }
    }
    assert!(TaskSpec::builtin("juggle").unwrap_err().rule.contains("reach, hold_phone"));
}

#[test]
fn the_reach_cube_is_out_of_the_arms_reach() {
    let task = TaskSpec::builtin("reach").unwrap();
    let robot = robot::RobotDescription::panda();
    // Every link is rigid, so the TCP is never farther from joint 2's origin (fixed at the
    // shoulder, whatever q is) than the sum of the distances between consecutive frame
    // origins after it; 5 cm more covers the fingers.
    let f = robot.frames(&robot.rest);
    let mut points: Vec<DVec3> = f.links.iter().map(|l| l.translation).collect();
    points.push(f.flange.translation);
    points.push(f.tcp.translation);
    let shoulder = points[1];
    let span: f64 = points[1..].windows(2).map(|w| (w[1] - w[0]).length()).sum();
    let bound = span + 0.05;
    let cube = task.scene.objects.iter().find(|o| o.name == "cube").unwrap();
    let sim::scene::ShapeSpec::Box { size } = cube.shape else { panic!("the cube is a box") };
    let (centre, half) = (DVec3::from(cube.pos), DVec3::from(size) / 2.0);
    let nearest = shoulder.clamp(centre - half, centre + half);
    let distance = (nearest - shoulder).length();
    eprintln!("cube {distance:.3} m from the shoulder, the arm spans at most {span:.3} m");
    assert!(distance > bound, "the cube is {distance} m away, the arm spans {bound} m");
    // And the solver agrees: no configuration puts the TCP on the cube's top.
    let top = DAffine3::from_rotation_translation(
        DQuat::from_rotation_x(std::f64::consts::PI),
        centre + DVec3::new(0.0, 0.0, half.z),
    );
    assert!(robot.inverse_kinematics(top, None, &robot::ik::IkOptions::default()).is_err());
    // The target pad is within reach, and so is some point along the axis of the tool as
    // it lies (a long tool is held at its near end, not at its middle).
    let down = |p: DVec3| {
        let pose =
            DAffine3::from_rotation_translation(DQuat::from_rotation_x(std::f64::consts::PI), p);
        robot.inverse_kinematics(pose, None, &robot::ik::IkOptions::default()).is_ok()
    };
    assert!(down(DVec3::new(0.3, 0.3, 0.05)));
    let yaw = task.tool.euler[2].to_radians();
    let axis = DVec3::new(yaw.cos(), yaw.sin(), 0.0);
    let slot = DVec3::from(task.tool.spawn) + DVec3::new(0.0, 0.0, 0.05);
    assert!(
        (0..=10).any(|k| down(slot - axis * (0.05 * k as f64))),
        "no point within 0.5 m behind the tool slot {slot} is reachable"
    );
}

#[test]
fn the_water_starts_in_its_container() {
    for (name, container) in [("fill_bottle", "cup"), ("transport_water", "tank")] {
        let task = TaskSpec::builtin(name).unwrap();
        let w = world(&task);
        let poses = sim::rollout::pose_records(&w);
        let cavities = task.cavities_of(&[container], &poses);
        let water = &w.mpm.as_ref().unwrap().sets[0].x;
        let inside =
            water.iter().filter(|p| cavities.contains(container, p.as_dvec3()).unwrap()).count();
        assert_eq!(inside, water.len(), "{name}: {inside} of {} in the {container}", water.len());
        eprintln!("{name}: {} particles in the {container}", water.len());
    }
}

#[test]
fn a_bad_task_file_names_the_field_and_the_rule() {
    let good: serde_json::Value =
        serde_json::from_str(include_str!("../../../assets/tasks/fill_bottle.json")).unwrap();
    let check = |edit: &dyn Fn(&mut serde_json::Value), path: &str, rule: &str| {
        let mut t = good.clone();
        edit(&mut t);
        let err = TaskSpec::from_json(&t.to_string()).unwrap_err();
        assert!(
            err.path.starts_with(path) && err.rule.contains(rule),
            "expected {path}: {rule}, got {err}"
        );
    };
    check(&|t| t["goal"] = "".into(), "goal", "must say");
    check(&|t| t["affordances"] = serde_json::json!([]), "affordances", "at least one");
    check(&|t| t["affordances"] = serde_json::json!(["juggle"]), "task", "juggle");
    check(&|t| t["colour"] = "red".into(), "task", "colour");
    check(&|t| t["scene"]["dt"] = 1.0.into(), "scene.dt", "within");
    check(&|t| t["scene"]["robot"] = serde_json::Value::Null, "scene.robot", "needs the robot");
    check(
        &|t| t["scene"]["objects"][0]["shape"]["mesh"] = "asset:vase".into(),
        "scene.objects[0].shape.mesh",
        "asset:NAME",
    );
    check(
        &|t| t["scene"]["objects"][0]["name"] = "tool".into(),
        "scene.objects[0].name",
        "designed tool",
    );
    check(&|t| t["assets"]["cup"]["wall"] = 0.5.into(), "assets.cup", "wall");
    check(&|t| t["tool"]["mass"] = 0.0.into(), "tool.mass", "within");
    check(&|t| t["tool"]["friction"] = (-1.0).into(), "tool.friction", "within");
    check(&|t| t["settle"] = 31.0.into(), "settle", "within [0, 30] s");
    check(&|t| t["metric"]["container"] = "vase".into(), "metric", "'vase'");
    check(&|t| t["scene"]["mpm"] = serde_json::Value::Null, "metric", "dough or water");
    check(
        &|t| {
            t["metric"] = serde_json::json!({ "kind": "flatten", "target": 0.03, "quantile": 2.0 })
        },
        "metric.quantile",
        "within",
    );
    check(
        &|t| t["metric"] = serde_json::json!({ "kind": "lift", "object": "cup", "rise": -1.0 }),
        "metric.rise",
        "positive",
    );
}

/// fill_bottle's cup of water left standing keeps its water at its level. Particles stopped
/// on the cup's floor (6 mm, a cell) while the velocity field still flowed into it packed
/// there at J = 1: in 1.5 s its top fell from 7.6 cm to the floor, half of it through the floor.
#[test]
fn fill_bottles_water_stands_in_its_cup_at_its_level() {
    let task = TaskSpec::builtin("fill_bottle").unwrap();
    let mut w = world(&task);
    let top = |w: &sim::World| {
        w.mpm.as_ref().unwrap().sets[0].x.iter().map(|p| p.z).fold(f32::MIN, f32::max)
    };
    let start = top(&w);
    while w.time < 1.5 {
        w.step();
    }
    let poses = sim::rollout::pose_records(&w);
    let cavities = task.cavities_of(&["cup"], &poses);
    let water = &w.mpm.as_ref().unwrap().sets[0].x;
    let inside = water.iter().filter(|p| cavities.contains("cup", p.as_dvec3()).unwrap()).count();
    eprintln!("top {start:.4} -> {:.4} m; {inside} of {} in the cup", top(&w), water.len());
    // A few lie on the cavity's wall, which the fill metric does not count as inside.
    assert!(inside * 100 >= water.len() * 99, "{} particles left the cup", water.len() - inside);
    assert!(top(&w) > start - 0.01, "the water's top sank from {start} to {} m", top(&w));
}

#[test]
fn a_coarsening_factor_outside_one_to_four_is_refused_with_the_rule() {
    assert_eq!(tasks::check_coarse(1.0), Ok(1.0));
    assert_eq!(tasks::check_coarse(4.0), Ok(4.0));
    for bad in [0.5, 4.5, f64::NAN, f64::INFINITY] {
        let rule = tasks::check_coarse(bad).unwrap_err();
        assert!(rule.starts_with("must be within [1, 4], got "), "{bad}: {rule}");
    }
}
