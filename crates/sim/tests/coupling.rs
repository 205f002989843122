//! Two-way coupling of rigid bodies and MPM water: a box lighter than water floats, a box
//! heavier than water sinks.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use sim::{SceneSpec, World};

/// A 4 cm box of `density` dropped into 5 cm of water in a 10 cm tank; its height after 1.5 s.
fn box_height(density: f64) -> f64 {
    let wall = |name: &str, pos: [f64; 3], size: [f64; 3]| serde_json::json!({ "name": name, "shape": { "kind": "box", "size": size }, "pos": pos, "fixed": true, "friction": 0.0 });
    let spec = serde_json::json!({
        "objects": [
            wall("east", [0.06, 0.0, 0.05], [0.02, 0.14, 0.1]),
            wall("west", [-0.06, 0.0, 0.05], [0.02, 0.14, 0.1]),
            wall("north", [0.0, 0.06, 0.05], [0.1, 0.02, 0.1]),
            wall("south", [0.0, -0.06, 0.05], [0.1, 0.02, 0.1]),
            { "name": "box", "shape": { "kind": "box", "size": [0.04, 0.04, 0.04] }, "pos": [0.0, 0.0, 0.075],
              "mass": density * 0.04f64.powi(3), "friction": 0.0 }
        ],
        "mpm": { "lo": [-0.09, -0.09, -0.03], "hi": [0.09, 0.09, 0.15], "dx": 0.01,
                 "bodies": [{ "material": "water", "lo": [-0.05, -0.05, 0.0], "hi": [0.05, 0.05, 0.05] }] }
    });
    let mut world = World::new(&SceneSpec::from_json(&spec.to_string()).unwrap()).unwrap();
    for _ in 0..150 {
        world.step();
    }
    assert!(world.blown_up().is_none(), "{:?}", world.blown_up());
    world.object_pose("box").unwrap().translation.z
}

#[test]
fn a_box_lighter_than_water_floats_and_a_heavier_one_sinks() {
    let light = box_height(400.0);
    let heavy = box_height(3000.0);
    // Floating: held up by the water clear of the tank's floor, its top above the 5 cm
    // water line. (Archimedes puts its bottom at about 3.6 cm; this coarse 1 cm grid lets it
    // ride lower, at about 2 cm.)
    assert!(light - 0.02 > 0.01, "the light box sank: centre at {light}");
    assert!(light + 0.02 > 0.05, "the light box went under: centre at {light}");
    // Sinking: on the floor of the tank.
    assert!(heavy < 0.025, "the heavy box stayed up: centre at {heavy}");
}

#[test]
fn resting_dough_sleeps_until_something_moves_near_it() {
    let spec = serde_json::json!({
        "objects": [
            { "name": "far", "shape": { "kind": "box", "size": [0.04, 0.04, 0.04] }, "pos": [0.25, 0.0, 0.02] },
            { "name": "plate", "shape": { "kind": "box", "size": [0.1, 0.1, 0.01] }, "pos": [0.0, 0.0, 0.3], "mass": 0.05 }
        ],
        "mpm": { "lo": [-0.1, -0.1, -0.03], "hi": [0.1, 0.1, 0.4], "dx": 0.01,
                 "bodies": [{ "material": "dough", "lo": [-0.03, -0.03, 0.0], "hi": [0.03, 0.03, 0.04] }] }
    });
    let mut world = World::new(&SceneSpec::from_json(&spec.to_string()).unwrap()).unwrap();
    // The plate falls from 30 cm: the dough settles first and sleeps while the plate is
    // still far, then wakes when it comes close and holds it up.
    let mut slept = false;
    for _ in 0..100 {
        let before = world.mpm.as_ref().unwrap().time;
        world.step();
        slept |= world.mpm.as_ref().unwrap().time == before;
    }
    assert!(slept, "the dough never slept");
    assert!(world.blown_up().is_none());
    let plate = world.object_pose("plate").unwrap().translation.z;
    let top = world.mpm.as_ref().unwrap().material_bounds().unwrap().1.z;
    assert!(
        plate > 0.03 && (plate - f64::from(top)) < 0.02,
        "the plate at {plate}, the dough's top at {top}"
    );
}
