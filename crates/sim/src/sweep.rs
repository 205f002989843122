//! The rigid benchmark scenes: (a) the Genesis anchor's (`shared/anchors/genesis/genesis_rigid.py`),
//! the arm on a floor beside four 4 cm boxes, tracking a sinusoidal joint target; (b) the arm
//! grasping a bar and pushing a free box with it. Shared by `robotsmith bench rigid` and tests.

use crate::scene::SceneSpec;
use crate::world::World;

/// The arm's home pose and the sweep's amplitude per joint, radians (the anchor's numbers).
pub const HOME: [f64; 7] = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.79];
pub const AMPLITUDE: [f64; 7] = [0.8, 0.4, 0.3, 0.3, 0.3, 0.3, 0.3];

/// The scene with `boxes` boxes on a 0.55 m arc in front of the arm, at step `dt`.
pub fn sweep_scene(boxes: usize, dt: f64) -> SceneSpec {
    let objects: Vec<serde_json::Value> = (0..boxes)
        .map(|i| {
            let a = -0.6 + 1.2 * i as f64 / (boxes.max(2) - 1) as f64;
            serde_json::json!({
                "name": format!("box{i}"),
                "shape": { "kind": "box", "size": [0.04, 0.04, 0.04] },
                "pos": [0.55 * a.cos(), 0.55 * a.sin(), 0.02],
                "mass": 0.064
            })
        })
        .collect();
    let spec = serde_json::json!({ "dt": dt, "objects": objects, "robot": { "initial": HOME } });
    // Built from constants within every rule; a failure here is a programming error.
    SceneSpec::from_json(&spec.to_string()).unwrap_or_else(|e| unreachable!("sweep scene: {e}"))
}

/// The joint target at control step `k`: 0.5 Hz sinusoid about the home pose.
pub fn sweep_target(k: usize, dt: f64) -> [f64; 7] {
    let s = (2.0 * std::f64::consts::PI * 0.5 * k as f64 * dt).sin();
    std::array::from_fn(|i| HOME[i] + AMPLITUDE[i] * s)
}

/// Run the sweep for `steps` control steps and hand back the world.
pub fn run_sweep(boxes: usize, dt: f64, steps: usize) -> World {
    let mut world =
        World::new(&sweep_scene(boxes, dt)).unwrap_or_else(|e| unreachable!("sweep scene: {e}"));
    for k in 0..steps {
        world.set_arm_targets(&sweep_target(k, dt));
        world.step();
    }
    world
}

/// Scene (b): a 20 cm bar to grasp and a 6 cm box to push with it, and the actions.
pub fn push_scene_and_actions() -> (SceneSpec, Vec<crate::rollout::Action>) {
    let scene = serde_json::json!({
        "robot": { "model": "panda" },
        "objects": [
            { "name": "bar", "shape": { "kind": "box", "size": [0.03, 0.2, 0.03] }, "pos": [0.45, -0.25, 0.015], "mass": 0.15 },
            { "name": "box", "shape": { "kind": "box", "size": [0.06, 0.06, 0.06] }, "pos": [0.5, 0.05, 0.03], "mass": 0.2 }
        ]
    });
    // The bar is held across its middle, along Y; its far end pushes the box along +Y.
    let actions = serde_json::json!([
        { "grasp": { "obj": "bar", "euler": [180, 0, 90] } },
        { "move": { "pos": [0.5, -0.15, 0.12], "euler": [180, 0, 90] } },
        { "move": { "pos": [0.5, -0.15, 0.035], "euler": [180, 0, 90] } },
        { "move": { "pos": [0.5, 0.04, 0.035], "euler": [180, 0, 90] } }
    ]);
    // Constants within every rule; a failure here is a programming error.
    let scene = SceneSpec::from_json(&scene.to_string())
        .unwrap_or_else(|e| unreachable!("push scene: {e}"));
    let actions =
        serde_json::from_value(actions).unwrap_or_else(|e| unreachable!("push actions: {e}"));
    (scene, actions)
}
