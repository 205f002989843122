//! Grasping by friction: a cube and a tool are grasped from the top, lifted, carried and
//! still held; released, they fall; a block too heavy for the finger force slips out.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use glam::{DAffine3, DVec3};
use sim::{Actor, SceneSpec, World};

const TOP: [f64; 3] = [180.0, 0.0, 0.0];

fn world(objects: serde_json::Value) -> World {
    let spec = serde_json::json!({ "robot": { "model": "panda" }, "objects": objects });
    World::with_meshes(&SceneSpec::from_json(&spec.to_string()).unwrap(), &|n: &str| {
        built_tool(n).map(Into::into)
    })
    .unwrap()
}

/// Example tools from `assets/tools/`, built into meshes as `robotsmith tool build` does.
fn built_tool(name: &str) -> Option<geometry::Mesh> {
    let path = format!("{}/../../assets/tools/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let design = tool::ToolDesign::from_json(&std::fs::read_to_string(path).ok()?).ok()?;
    Some(tool::build(&design, &tool::NoMeshSource, &tool::BuildOptions::default()).ok()?.mesh)
}

fn z(world: &World, name: &str) -> f64 {
    world.object_pose(name).unwrap().translation.z
}

/// Grasp from the top, lift to 0.2 m, carry 0.3 m sideways at 0.5 m/s; the object must
/// still be in the hand. Then release it and see it fall.
fn grasp_lift_carry_release(mut w: World, name: &str) {
    let mut actor = Actor::default();
    w.grasp(&mut actor, name, TOP).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(actor.held.is_some());
    let tcp = w.tcp_pose().unwrap();
    let up = DAffine3 {
        translation: DVec3::new(
            tcp.translation.x,
            tcp.translation.y,
            0.2 + tcp.translation.z - z(&w, name),
        ),
        ..tcp
    };
    w.move_linear(&actor, up, 0.2).unwrap();
    assert!(z(&w, name) > 0.18, "{name} lifted only to {}", z(&w, name));
    let over = DAffine3 { translation: up.translation + DVec3::new(0.0, 0.3, 0.0), ..up };
    w.move_linear(&actor, over, 0.5).unwrap();
    let object = w.object_pose(name).unwrap().translation;
    let hand = w.tcp_pose().unwrap().translation;
    assert!(
        object.z > 0.18 && (object - hand).length() < 0.08,
        "{name} dropped: at {object}, hand at {hand}"
    );
    w.release(&mut actor).unwrap();
    for _ in 0..100 {
        w.step();
    }
    assert!(z(&w, name) < 0.1, "{name} did not fall: {}", z(&w, name));
}

#[test]
fn a_5_cm_cube_is_grasped_lifted_carried_and_released() {
    let w = world(serde_json::json!([
        { "name": "cube", "shape": { "kind": "box", "size": [0.05, 0.05, 0.05] }, "pos": [0.5, -0.1, 0.025], "mass": 0.1 }
    ]));
    grasp_lift_carry_release(w, "cube");
}

#[test]
fn a_25_cm_hook_tool_is_grasped_by_its_shaft() {
    // The hook example as built (an L of 12 mm bars), lying flat as printed.
    let w = world(serde_json::json!([
        { "name": "hook", "shape": { "kind": "mesh", "mesh": "hook" }, "pos": [0.45, -0.1, 0.006], "mass": 0.06 }
    ]));
    grasp_lift_carry_release(w, "hook");
}

#[test]
fn the_presser_tool_is_grasped_by_its_handle() {
    // Board (12 x 12 x 1 cm) on the floor, the 3 cm handle standing up from it.
    let w = world(serde_json::json!([
        { "name": "presser", "shape": { "kind": "mesh", "mesh": "presser" }, "pos": [0.5, -0.1, 0.005], "mass": 0.25 }
    ]));
    grasp_lift_carry_release(w, "presser");
}

/// A mesh object whose convex pieces come from a decomposition rests flat on the ground
/// when each piece keeps only the vertices that shape it (within a quarter millimetre):
/// the presser dropped from 4 cm lies on its board as its exact pieces do. With every
/// vertex V-HACD gives (the default), the same presser sank 12 mm into the ground, tipped.
#[test]
fn decomposed_pieces_within_a_tolerance_rest_flat_on_the_ground() {
    let mesh = built_tool("presser").unwrap();
    let params = geometry::DecompositionParams { tolerance: 2.5e-4, ..Default::default() };
    let hulls = geometry::convex_decomposition(&mesh, &params);
    assert!(hulls.iter().all(|h| h.vertices.len() <= 64), "{:?}", hulls.len());
    let spec = serde_json::json!({ "objects": [
        { "name": "presser", "shape": { "kind": "mesh", "mesh": "presser" }, "pos": [0.5, -0.1, 0.045], "mass": 0.25 }
    ] });
    let object = sim::SceneMesh { mesh, hulls };
    let spec = SceneSpec::from_json(&spec.to_string()).unwrap();
    let mut w = World::with_meshes(&spec, &|_: &str| Some(object.clone())).unwrap();
    for _ in 0..200 {
        w.step();
    }
    let pose = w.object_pose("presser").unwrap();
    let tilt = pose.matrix3.z_axis.angle_between(DVec3::Z).to_degrees();
    assert!((pose.translation.z - 0.005).abs() < 1e-3, "rests at {}", pose.translation);
    assert!(tilt < 0.5, "tipped {tilt} degrees");
}

/// The most a two-finger friction grip holds: 2 x force x mu / g, with rapier's friction
/// the mean of the pad's and the object's.
fn holding_limit_kg(object_friction: f64) -> f64 {
    let panda = robot::RobotDescription::panda();
    2.0 * panda.hand.finger_force * (1.0 + object_friction) / 2.0 / 9.81
}

fn lifts(mass: f64) -> bool {
    let mut w = world(serde_json::json!([
        { "name": "block", "shape": { "kind": "box", "size": [0.05, 0.05, 0.05] }, "pos": [0.5, -0.1, 0.025], "mass": mass, "friction": 0.8 }
    ]));
    let mut actor = Actor::default();
    w.grasp(&mut actor, "block", TOP).is_ok() && z(&w, "block") > 0.09
}

#[test]
fn the_friction_limit_is_real() {
    let limit = holding_limit_kg(0.8);
    assert!((3.0..4.5).contains(&limit), "{limit}");
    assert!(
        lifts(0.6 * limit),
        "{:.2} kg, below the {limit:.2} kg limit, should lift",
        0.6 * limit
    );
    assert!(
        !lifts(1.6 * limit),
        "{:.2} kg, above the {limit:.2} kg limit, should slip",
        1.6 * limit
    );
}
