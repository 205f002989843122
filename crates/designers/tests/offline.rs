//! The offline designer on the nine built-in tasks: every tool builds closed, manifold and
//! in one piece, has one graspable handle the gripper fits around, keeps the size relations
//! its task needs, is the same bytes every time, and stays one piece when resized through
//! its parameters; tasks that lack what an affordance needs are refused by field.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use designers::offline::{self, Design};
use tasks::{Affordance, TaskSpec};
use tool::{BuildOptions, BuiltTool, Geom, NoMeshSource, ToolDesign};

fn build(tool: &ToolDesign) -> BuiltTool {
    tool::build(tool, &NoMeshSource, &BuildOptions::default()).unwrap()
}

/// The volume of the handle, which the build's volume includes.
fn handle_volume(d: &Design) -> f64 {
    let [w, t, l] = size(d, "handle")[..] else { panic!("the handle is a square bar") };
    w * t * l
}

fn size(d: &Design, part: &str) -> Vec<f64> {
    d.tool.parts.iter().find(|p| p.name == part).unwrap().parameters.clone()
}

/// Design for a built-in task, build it, run the checks every tool must pass, then the
/// task's own size relations.
fn check(task: &str, relations: impl Fn(&TaskSpec, &Design, &BuiltTool)) {
    let spec = TaskSpec::builtin(task).unwrap();
    let d = offline::design(&spec).unwrap();
    assert_eq!(d.affordance, spec.affordances[0], "{task}");
    assert!(d.rationale.starts_with("Offline designer"), "{task}: {}", d.rationale);

    let built = build(&d.tool);
    let r = &built.report;
    assert!(r.problems().is_empty(), "{task}: {:?}", r.problems());
    assert!(r.topology.watertight && r.topology.manifold, "{task}: {:?}", r.topology);
    assert_eq!(r.topology.components, 1, "{task}");

    let graspable: Vec<_> = d.tool.parts.iter().filter(|p| p.is_graspable).collect();
    assert_eq!(graspable.len(), 1, "{task}");
    let handle = graspable[0];
    // A bar of square section (flat on the finger pads), or round on a tool that rolls
    // where it lies (the funnel), narrower than the gripper opens.
    let p = &handle.parameters;
    let [w, t, l] = match handle.geom {
        Geom::Cube => [p[0], p[1], p[2]],
        Geom::Cylinder if task == "fill_bottle" => [2.0 * p[0], 2.0 * p[0], p[1]],
        other => panic!("{task}: a {other:?} handle"),
    };
    assert!(w == t && w < 0.07, "{task}: handle {:?}", handle.parameters);
    assert!((0.08..=0.12).contains(&l), "{task}: {:?}", handle.parameters);

    // The hint is where the built handle is, and fits the gripper.
    let g = d.grasp;
    assert!(g.diameter < 0.07, "{task}: {g:?}");
    assert!((g.diameter - w).abs() < 1e-6, "{task}: {g:?}");
    assert!((g.length - l).abs() < 1e-6, "{task}: {g:?}");
    assert_eq!(g.axis.iter().map(|a| a * a).sum::<f64>(), 1.0, "{task}: {g:?}");
    let leaves = built.solid.leaves_of(built.graspable_part);
    let b = leaves.iter().fold(geometry::Aabb::EMPTY, |b, m| b.union(&m.aabb()));
    for k in 0..3 {
        assert!((b.center()[k] - g.center[k]).abs() < 1e-9, "{task}: {g:?} vs {b:?}");
        assert!(r.aabb.min[k] <= g.center[k] && g.center[k] <= r.aabb.max[k], "{task}");
    }

    relations(&spec, &d, &built);

    // Deterministic: the same task, the same bytes.
    let again = offline::design(&spec).unwrap();
    assert_eq!(
        serde_json::to_string(&d.tool).unwrap(),
        serde_json::to_string(&again.tool).unwrap(),
        "{task}"
    );
    assert_eq!(d, again, "{task}");

    // Optimisable: every size and offset scaled by 1.2 still validates and builds in one
    // piece (the placement stays: its own scale would grow the whole tool once more).
    let params = d.tool.parameters();
    assert!(!params.is_empty(), "{task}");
    let scaled: Vec<f64> = params
        .iter()
        .map(|p| if p.name.starts_with("placement.") { p.value } else { 1.2 * p.value })
        .collect();
    let grown = d.tool.with_parameters(&scaled).unwrap();
    let built = build(&grown);
    assert_eq!(built.report.topology.components, 1, "{task} scaled: {:?}", built.report.problems());
    assert!(built.report.topology.watertight, "{task} scaled");
    let hint = offline::grasp_hint(&grown).unwrap();
    assert!((hint.diameter - 1.2 * g.diameter).abs() < 1e-6, "{task} scaled: {hint:?}");
}

#[test]
fn flatten_dough_presser_covers_the_footprint() {
    check("flatten_dough", |_, d, _| {
        let board = size(d, "board");
        assert!(board[0] >= 0.06 && board[1] >= 0.07, "{board:?}");
        assert!(board[2] <= 0.02, "{board:?}");
        assert_eq!(d.grasp.axis, [0.0, 0.0, 1.0], "the handle stands up from the board");
    });
}

#[test]
fn cut_dough_blade_is_thin_and_longer_than_the_bar_is_wide() {
    check("cut_dough", |_, d, _| {
        let blade = size(d, "blade");
        let thickness = blade.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(thickness <= 0.005, "{blade:?}");
        // The bar is 0.12 m along X and 0.03 m across Y: the blade spans Y.
        assert!(blade[1] > 0.03, "{blade:?}");
        assert!(blade[2] > 0.03, "taller than the dough: {blade:?}");
    });
}

#[test]
fn transport_water_scoop_carries_water_and_clears_the_tank() {
    check("transport_water", |_, d, built| {
        let [radius, depth, wall] = size(d, "bowl_wall")[..] else { panic!() };
        let inner = radius - wall;
        let litres = std::f64::consts::PI * inner * inner * (depth - wall) * 1000.0;
        assert!(litres > 0.05, "{litres} L");
        // No wider than the cup's mouth (0.07 m), so also narrower than the tank (0.17 m).
        assert!(2.0 * radius <= 0.07 + 1e-9, "{radius}");
        // The handle is above the tank's 0.14 m rim when the bowl is near the floor (0.04 m).
        let bottom = built.report.aabb.min[2];
        assert!(d.grasp.center[2] - d.grasp.diameter / 2.0 - bottom > 0.14 - 0.04, "{:?}", d.grasp);
    });
}

#[test]
fn fill_bottle_funnel_spout_fits_the_mouth_and_the_cone_catches_the_cup() {
    check("fill_bottle", |_, d, _| {
        let spout = size(d, "spout");
        let outer = size(d, "outer");
        // The bottle's mouth: neck radius 0.016 less the wall 0.006.
        assert!(spout[0] < 0.010, "{spout:?}");
        assert!(spout[0] - spout[2] >= 0.005, "a bore of at least 1 cm: {spout:?}");
        // The cup's inside: outer radius 0.038 less the wall 0.006.
        assert!(outer[1] > 0.032, "{outer:?}");
        assert_eq!(outer[0], spout[0], "the cone narrows to the spout");
    });
}

/// The funnel is set where it works: upright on the bottle's axis, its spout down the neck
/// and its cone, where it is as wide as the mouth, 1 mm above the rim. Other tools lie at
/// the task's slot for the robot to fetch.
#[test]
fn the_funnel_is_placed_in_the_bottle_and_the_others_at_the_slot() {
    check("fill_bottle", |spec, d, built| {
        let bottle = spec.scene.objects.iter().find(|o| o.name == "bottle").unwrap();
        let p = &d.tool.placement;
        assert_eq!(p.euler, [0.0, 0.0, 180.0], "upright, the handle turned to +X");
        assert_eq!([p.pos[0], p.pos[1]], [bottle.pos[0], bottle.pos[1]]);
        let rim = bottle.pos[2] + 0.22;
        let lowest = p.pos[2] + built.report.aabb.min.z;
        assert!(lowest < rim - 0.02, "the spout reaches {lowest} m, the rim is at {rim} m");
        // The outer cone (centred on the origin, 6 cm tall) is 2 cm across where it sits.
        let outer = size(d, "outer");
        let slope = (outer[1] - outer[0]) / outer[2];
        let at_rim = outer[0] + slope * (rim - (p.pos[2] - outer[2] / 2.0));
        assert!((at_rim - 0.010).abs() < 0.001, "the cone is {at_rim} m in radius at the rim");
    });
    for task in ["reach", "cut_dough", "transport_water"] {
        let spec = TaskSpec::builtin(task).unwrap();
        let p = offline::design(&spec).unwrap().tool.placement;
        assert_eq!((p.pos, p.euler), (spec.tool.spawn, spec.tool.euler), "{task}");
    }
}

#[test]
fn lift_piggy_key_goes_in_along_the_slot_and_hooks_across_it() {
    check("lift_piggy", |_, d, _| {
        let (bar, stem) = (size(d, "crossbar"), size(d, "stem"));
        // The default piggy bank: slot 40 x 5 mm through a 20 mm shell, hollow 36 mm wide.
        assert!(bar[1] < 0.005 && bar[0] < 0.04, "goes in along the slot: {bar:?}");
        assert!(bar[0] < 0.036, "turns in the hollow: {bar:?}");
        assert!(bar[0] > 0.005 + 0.02, "reaches 1 cm past each edge turned across: {bar:?}");
        let diagonal = stem[0].hypot(stem[1]);
        assert!(diagonal < 0.005, "the stem turns in the slot: {stem:?}");
        assert!(stem[2] > 0.02, "the crossbar clears the shell: {stem:?}");
        // The bow and handle ride above the stem, so the crossbar can go in all the way.
        assert!(d.grasp.center[2] > stem[2], "{:?}", d.grasp);
    });
}

#[test]
fn hold_phone_stand_slot_takes_the_phone() {
    check("hold_phone", |_, d, built| {
        let slot = size(d, "slot");
        let base = size(d, "base");
        assert!(slot[1] > 0.008, "wider than the phone is thick: {slot:?}");
        assert!(slot[0] > 0.07, "longer than the phone is wide: {slot:?}");
        assert!(slot[0] < base[0] && slot[1] < base[1], "{slot:?} in {base:?}");
        // The slot is a pocket: the tool is solid under it, so less than the full block.
        let v = built.report.mass.volume - handle_volume(d);
        let pocket = slot[0] * slot[1] * slot[2] / 2.0;
        assert!(v < base.iter().product::<f64>() - 0.9 * pocket, "{v}");
    });
}

#[test]
fn lift_bowl_tines_pass_under_the_lip() {
    check("lift_bowl", |_, d, _| {
        let crossbar = size(d, "crossbar");
        let tine = size(d, "tine_left");
        assert_eq!(tine, size(d, "tine_right"));
        let (outer, inner) = (crossbar[1], crossbar[1] - 2.0 * tine[1]);
        // The default bowl: rim radius 0.1, wall radius under the lip 0.088.
        assert!(outer < 0.2, "inside the rim: {outer}");
        assert!(inner > 0.176 + 0.009, "4.5 mm clear of the wall each side: {inner}");
        assert!(tine[0] > 0.2, "longer than the bowl is wide: {tine:?}");
    });
}

#[test]
fn reach_rake_gets_behind_the_cube() {
    check("reach", |_, d, built| {
        let reach = built.report.aabb.max[0] - d.grasp.center[0];
        assert!(reach >= 0.45, "{reach}");
        // The cube's far side is 1.30 m out; the gripper works the ground to 0.6 m.
        assert!((reach - 0.703).abs() < 0.01, "about 0.7 m: {reach}");
        assert_eq!(d.grasp.axis, [1.0, 0.0, 0.0], "the handle continues the shaft");
        let crossbar = size(d, "crossbar");
        assert!(crossbar[1] > 0.1, "wider than the cube: {crossbar:?}");
        assert!(crossbar[2] > 0.1, "taller than the cube, so the shaft passes over it");
    });
}

#[test]
fn dough_calabash_mould_is_hollow_and_open_below() {
    check("dough_calabash", |_, d, built| {
        let shell = size(d, "shell");
        let solid: f64 = shell.iter().product();
        let v = built.report.mass.volume - handle_volume(d);
        // The two lobes (r 0.03 and 0.02, overlapping a little) are carved out.
        assert!(v < solid - 1.2e-4, "{v} of {solid}");
        // One closed surface: a sealed hollow would be a second, inner one, so the
        // cavity is open (at the bottom, where the mouth runs through the shell).
        assert_eq!(size(d, "lobe_lower"), [0.03]);
        assert_eq!(size(d, "lobe_upper"), [0.02]);
        assert_eq!(d.grasp.axis, [0.0, 0.0, 1.0], "pressed down from above");
    });
}

#[test]
fn affordances_the_scene_cannot_support_are_refused_by_field() {
    let cases = [
        ("flatten_dough", Affordance::Funnel, "assets"),
        ("reach", Affordance::FlatPress, "scene.mpm.bodies"),
        ("fill_bottle", Affordance::ThinBlade, "scene.mpm.bodies"),
        ("flatten_dough", Affordance::LongReach, "metric"),
        ("hold_phone", Affordance::LiftingLip, "assets"),
        ("lift_bowl", Affordance::SlotInsert, "assets"),
    ];
    for (task, affordance, field) in cases {
        let spec = TaskSpec::builtin(task).unwrap();
        let err = offline::design_for(affordance, &spec).unwrap_err();
        assert_eq!(err.field, field, "{task} {affordance:?}: {err}");
        assert!(!err.rule.is_empty(), "{task} {affordance:?}");
    }
    let mut spec = TaskSpec::builtin("reach").unwrap();
    spec.affordances.clear();
    assert_eq!(offline::design(&spec).unwrap_err().field, "affordances");
}

#[test]
fn a_user_may_pick_another_affordance_the_scene_supports() {
    // The calabash task's dough can be flattened or cut as well as moulded.
    let spec = TaskSpec::builtin("dough_calabash").unwrap();
    for affordance in [Affordance::FlatPress, Affordance::ThinBlade] {
        let d = offline::design_for(affordance, &spec).unwrap();
        assert_eq!(d.affordance, affordance);
        assert!(build(&d.tool).report.problems().is_empty(), "{affordance:?}");
    }
}

/// The committed designs in assets/tools/offline are what the designer makes today;
/// `UPDATE_EXPECT=1` rewrites them.
#[test]
fn committed_designs_match() {
    let dir = format!("{}/../../assets/tools/offline", env!("CARGO_MANIFEST_DIR"));
    for task in tasks::task::BUILTIN {
        let d = offline::design(&TaskSpec::builtin(task).unwrap()).unwrap();
        let text = serde_json::to_string_pretty(&d.tool).unwrap() + "\n";
        let path = format!("{dir}/{task}.json");
        if std::env::var_os("UPDATE_EXPECT").is_some() {
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(&path, &text).unwrap();
        }
        let committed = std::fs::read_to_string(&path).unwrap();
        assert_eq!(committed, text, "{path} is stale; rerun with UPDATE_EXPECT=1");
        assert_eq!(ToolDesign::from_json(&committed).unwrap(), d.tool, "{task}");
    }
}
