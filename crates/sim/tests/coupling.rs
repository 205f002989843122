//! Two-way coupling of rigid bodies and water (the MPM liquid and the particle fluid): a
//! box lighter than water floats, a box heavier than water sinks.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use sim::{SceneSpec, World};

/// A 10 cm tank's four frictionless walls, 10 cm high, standing on the ground.
fn tank_walls() -> Vec<serde_json::Value> {
    let wall = |name: &str, pos: [f64; 3], size: [f64; 3]| serde_json::json!({ "name": name, "shape": { "kind": "box", "size": size }, "pos": pos, "fixed": true, "friction": 0.0 });
    vec![
        wall("east", [0.06, 0.0, 0.05], [0.02, 0.14, 0.1]),
        wall("west", [-0.06, 0.0, 0.05], [0.02, 0.14, 0.1]),
        wall("north", [0.0, 0.06, 0.05], [0.1, 0.02, 0.1]),
        wall("south", [0.0, -0.06, 0.05], [0.1, 0.02, 0.1]),
    ]
}

/// A 4 cm box of `density` dropped into 5 cm of water in a 10 cm tank; its height after 1.5 s.
fn box_height(density: f64) -> f64 {
    box_height_in(density, serde_json::json!({ "dx": 0.01 }))
}

/// [`box_height`] with the water's solver and spacing from `water` (`dx`, `solver`).
fn box_height_in(density: f64, water: serde_json::Value) -> f64 {
    let mut objects = tank_walls();
    objects.push(
        serde_json::json!({ "name": "box", "shape": { "kind": "box", "size": [0.04, 0.04, 0.04] }, "pos": [0.0, 0.0, 0.075],
              "mass": density * 0.04f64.powi(3), "friction": 0.0 }),
    );
    let spec = serde_json::json!({
        "objects": objects,
        "mpm": { "lo": [-0.09, -0.09, -0.03], "hi": [0.09, 0.09, 0.15], "dx": 0.01,
                 "bodies": [{ "material": "water", "lo": [-0.05, -0.05, 0.0], "hi": [0.05, 0.05, 0.05] }] }
    });
    let mut spec = spec;
    if let (Some(mpm), Some(extra)) = (spec["mpm"].as_object_mut(), water.as_object()) {
        for (k, v) in extra {
            mpm.insert(k.clone(), v.clone());
        }
    }
    if spec["mpm"]["solver"] == "sph" {
        spec["mpm"]["bodies"][0]["per_cell"] = 1.into();
    }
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

/// The same in the particle fluid at transport_water's 8 mm: the water's push on the box
/// is the walls' share of its density constraint, handed back as impulses.
#[test]
fn in_the_particle_fluid_a_light_box_floats_and_a_heavy_one_sinks() {
    let water = serde_json::json!({ "dx": 0.008, "solver": "sph" });
    let light = box_height_in(400.0, water.clone());
    let heavy = box_height_in(3000.0, water);
    eprintln!("light box centre at {light:.4} m, heavy at {heavy:.4} m");
    // Archimedes: 400 kg/m3 floats 1.6 cm deep in water about 5 cm deep, its centre near
    // 3.8 cm; clear of the floor and out of the water.
    assert!(light - 0.02 > 0.01, "the light box sank: centre at {light}");
    assert!(light + 0.02 > 0.05, "the light box went under: centre at {light}");
    assert!(heavy < 0.025, "the heavy box stayed up: centre at {heavy}");
}

#[test]
fn a_scene_with_dough_under_the_particle_fluid_is_refused_naming_the_body() {
    let spec = serde_json::json!({
        "mpm": { "lo": [-0.1, -0.1, 0.0], "hi": [0.1, 0.1, 0.2], "dx": 0.01, "solver": "sph",
                 "bodies": [{ "material": "dough", "lo": [-0.03, -0.03, 0.0], "hi": [0.03, 0.03, 0.04] }] }
    });
    let err = SceneSpec::from_json(&spec.to_string()).unwrap_err().to_string();
    assert!(err.contains("mpm.bodies[0].material") && err.contains("water only"), "{err}");
    let bad = serde_json::json!({ "mpm": { "lo": [0, 0, 0], "hi": [1, 1, 1], "dx": 0.01,
        "solver": "flip", "bodies": [] } });
    let err = SceneSpec::from_json(&bad.to_string()).unwrap_err().to_string();
    assert!(err.contains("solver") || err.contains("flip"), "{err}");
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
    // still far, then wakes when it comes close and holds it up. The 50 g plate bounces on
    // the dough for a second or two (the explicit coupling) before it rests: it is judged
    // after 4 s, not while still in the air.
    let mut slept = false;
    for _ in 0..400 {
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

/// Still water in a tank sleeps though a free board lies beside the tank, still, its
/// bounding ball reaching over the water: only a body within a few cells of the water
/// itself keeps it stepped (a box floating on it, above), not one whose ball comes near.
#[test]
fn still_water_sleeps_beside_a_board_lying_still_near_its_tank() {
    let mut objects = tank_walls();
    // 3 cm clear of the tank's east wall, 5 cm of the water; its ball's radius is 21 cm.
    objects.push(serde_json::json!({ "name": "board", "shape": { "kind": "box", "size": [0.3, 0.3, 0.01] }, "pos": [0.25, 0.0, 0.005], "mass": 0.2 }));
    let spec = serde_json::json!({
        "objects": objects,
        "mpm": { "lo": [-0.09, -0.09, -0.03], "hi": [0.09, 0.09, 0.15], "dx": 0.008, "solver": "sph",
                 "bodies": [{ "material": "water", "lo": [-0.05, -0.05, 0.0], "hi": [0.05, 0.05, 0.04], "per_cell": 1 }] }
    });
    let mut world = World::new(&SceneSpec::from_json(&spec.to_string()).unwrap()).unwrap();
    let mut stepped_late = 0;
    for k in 0..300 {
        let before = world.mpm.as_ref().unwrap().time;
        world.step();
        if k >= 250 && world.mpm.as_ref().unwrap().time != before {
            stepped_late += 1;
        }
    }
    assert!(world.blown_up().is_none(), "{:?}", world.blown_up());
    assert_eq!(
        stepped_late, 0,
        "the still water was stepped in {stepped_late} of the last 50 steps"
    );
    let board = world.object_pose("board").unwrap().translation;
    assert!(
        (board.x - 0.25).abs() < 1e-3 && (board.z - 0.005).abs() < 1e-3,
        "the board moved: {board}"
    );
}
