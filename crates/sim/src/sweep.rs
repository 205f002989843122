//! The rigid benchmark scene of the Genesis anchor (`shared/anchors/genesis/genesis_rigid.py`):
//! the arm on a floor with four 4 cm boxes around it, sweeping through them by tracking a
//! sinusoidal joint target. Shared by `robotsmith bench rigid` and the determinism test.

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
