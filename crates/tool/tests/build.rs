//! Building designs: the example tools are closed, one piece, within the face budget and
//! within 1 % of their analytic CSG volume (the issue asks for 2 %; the tighter bound
//! guards the sharp-edge placement); resizing through parameters keeps parts attached.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::f64::consts::PI;

use geometry::glam::DVec3;
use serde_json::json;
use tool::{BuildOptions, BuiltTool, NoMeshSource, ToolDesign};

fn load(name: &str) -> ToolDesign {
    let path = format!("{}/../../assets/tools/{name}.json", env!("CARGO_MANIFEST_DIR"));
    ToolDesign::from_json(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn build(design: &ToolDesign) -> BuiltTool {
    tool::build(design, &NoMeshSource, &BuildOptions::default()).unwrap()
}

fn check(name: &str, built: &BuiltTool, exact: f64) {
    let r = &built.report;
    assert!(r.problems().is_empty(), "{name}: {:?}", r.problems());
    assert!(r.topology.watertight && r.topology.manifold, "{name}: {:?}", r.topology);
    assert_eq!(r.topology.components, 1, "{name}");
    assert!(r.faces <= 3000, "{name}: {} faces", r.faces);
    let err = (r.mass.volume - exact).abs() / exact;
    println!(
        "{name}: {} faces, volume {:.5e} vs analytic {exact:.5e} ({:.2} %)",
        r.faces,
        r.mass.volume,
        err * 100.0
    );
    assert!(
        err < 0.01,
        "{name}: volume {} vs analytic {exact} ({:.2} %)",
        r.mass.volume,
        err * 100.0
    );
}

fn frustum(a: f64, b: f64, h: f64) -> f64 {
    PI * h / 3.0 * (a * a + a * b + b * b)
}

fn tube(r: f64, len: f64, t: f64) -> f64 {
    PI * (r * r - (r - t) * (r - t)) * len
}

#[test]
fn presser_is_board_plus_handle() {
    check("presser", &build(&load("presser")), 0.12 * 0.12 * 0.01 + PI * 0.015 * 0.015 * 0.08);
}

#[test]
fn hook_is_an_l_of_two_bars() {
    let built = build(&load("hook"));
    check("hook", &built, 0.25 * 0.012 * 0.012 + 0.012 * 0.06 * 0.012);
    // The foot runs along +y from the shaft's -y side: an L seen from above.
    let b = built.report.aabb;
    assert!((b.min.y + 0.006).abs() < 1e-3 && (b.max.y - 0.054).abs() < 1e-3, "{b:?}");
}

#[test]
fn funnel_is_a_hollow_cone_with_spout_collar_and_handle() {
    // Bowl: the outer frustum minus the inner one where they overlap in height (the inner
    // cone runs 5 mm past both ends with the same slope, so the wall is 3 mm across).
    let bowl = frustum(0.012, 0.048, 0.06) - frustum(0.009, 0.045, 0.06);
    let spout = tube(0.012, 0.04, 0.003);
    let collar = tube(0.048, 0.01, 0.003);
    let handle = 0.08 * 0.016 * 0.008;
    // The handle sinks 2 mm into the collar's outer wall (radius R): the overlap is the
    // handle's 16 mm width of the circle's segment beyond x = -(R - 2 mm), 8 mm tall.
    let (r, inner_x, w) = (0.048f64, 0.046f64, 0.008f64);
    let chord = |y: f64| (y * (r * r - y * y).sqrt() + r * r * (y / r).asin()) / 2.0;
    let overlap = ((chord(w) - chord(-w)) - inner_x * 2.0 * w) * 0.008;
    check("funnel", &build(&load("funnel")), bowl + spout + collar + handle - overlap);
}

#[test]
fn the_funnel_collides_as_exact_pieces_that_leave_its_cone_and_spout_open() {
    let built = build(&load("funnel"));
    let hulls = built.hulls();
    assert!((20..=tool::MAX_PIECES).contains(&hulls.len()), "{} pieces", hulls.len());
    let inside = |p: DVec3| geometry::in_convex_pieces(&hulls, p);
    // The cone's axis from its mouth down through the spout is open; the wall is solid.
    let b = built.report.aabb;
    let axis = |z: f64| DVec3::new(0.0, 0.0, z);
    for k in 1..10 {
        let z = b.min.z + 0.002 + (b.max.z - b.min.z - 0.004) * k as f64 / 10.0;
        assert!(!inside(axis(z)), "the axis is filled at z {z}");
    }
    // The outer cone runs from r 0.012 at its foot to 0.048 at its top, 6 cm tall, over a
    // 4 cm spout; its wall 1.5 mm inside the outer surface, half-way up.
    let (foot, top) = (b.min.z + 0.04, b.min.z + 0.10);
    let mid = (foot + top) / 2.0;
    let r = (0.012 + 0.048) / 2.0 - 0.0015;
    for k in 0..8 {
        let a = PI / 4.0 * k as f64 + 0.2;
        assert!(inside(DVec3::new(r * a.cos(), r * a.sin(), mid)), "the wall at {a}");
    }
    // Within a few per cent of the mesh's volume (the pieces' circles are 16-gons).
    let pieces: f64 = hulls.iter().map(|h| h.volume()).sum();
    let ratio = pieces / built.report.mass.volume;
    assert!((0.9..1.05).contains(&ratio), "pieces hold {ratio:.3} of the mesh's volume");
}

#[test]
fn the_same_design_builds_to_the_same_mesh() {
    let d = load("funnel");
    assert_eq!(build(&d).mesh, build(&d).mesh);
}

#[test]
fn parameters_list_sizes_offsets_and_placement_with_bounds() {
    let d = load("presser");
    let p = d.parameters();
    let names: Vec<&str> = p.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names[..7],
        [
            "parts.board.sx",
            "parts.board.sy",
            "parts.board.sz",
            "parts.handle.radius",
            "parts.handle.height",
            "assembly.root.attach.offset[0]",
            "assembly.root.attach.offset[1]",
        ]
    );
    assert_eq!(names.len(), 7 + 9);
    let radius = &p[3];
    assert_eq!((radius.value, radius.lower, radius.upper), (0.015, 0.0075, 0.03));
    let initial: Vec<f64> = p.iter().map(|p| p.value).collect();
    assert_eq!(d.with_parameters(&initial).unwrap(), d);
}

#[test]
fn resizing_the_handle_keeps_it_attached() {
    let d = load("presser");
    let params = d.parameters();
    let mut values: Vec<f64> = params.iter().map(|p| p.value).collect();
    let at = |name: &str| params.iter().position(|p| p.name == name).unwrap();
    values[at("parts.handle.height")] = 0.16; // double
    values[at("parts.handle.radius")] = 0.008; // about half
    values[at("parts.board.sz")] = 0.02; // thicker board moves the handle's base up
    let resized = d.with_parameters(&values).unwrap();
    let built = build(&resized);
    check("resized presser", &built, 0.12 * 0.12 * 0.02 + PI * 0.008 * 0.008 * 0.16);
    let top = built.report.aabb.max.z;
    assert!((top - (0.01 + 0.16)).abs() < 1e-3, "the handle sits on the board: top at {top}");
}

#[test]
fn parameters_out_of_bounds_are_refused_by_name() {
    let d = load("presser");
    let mut values: Vec<f64> = d.parameters().iter().map(|p| p.value).collect();
    assert_eq!(d.with_parameters(&values[1..]).unwrap_err().0[0].rule.code(), "parameter_count");
    values[3] = 0.1;
    let e = d.with_parameters(&values).unwrap_err();
    assert_eq!((e.0[0].path.as_str(), e.0[0].rule.code()), ("parts.handle.radius", "out_of_range"));
    values[3] = f64::NAN;
    let e = d.with_parameters(&values).unwrap_err();
    assert_eq!((e.0[0].path.as_str(), e.0[0].rule.code()), ("parts.handle.radius", "not_finite"));
}

#[test]
fn attach_offsets_are_parameters_that_move_the_part() {
    let d = load("presser");
    let params = d.parameters();
    let mut values: Vec<f64> = params.iter().map(|p| p.value).collect();
    let i = params.iter().position(|p| p.name == "assembly.root.attach.offset[0]").unwrap();
    values[i] = 0.02;
    let moved = build(&d.with_parameters(&values).unwrap());
    let handle = moved.solid.leaves_of(1)[0].aabb().center();
    assert!((handle.x - 0.02).abs() < 1e-9, "{handle}");
}

#[test]
fn a_part_that_does_not_touch_is_reported_as_a_separate_piece() {
    let d = ToolDesign::from_json(
        &json!({
            "name": "apart",
            "parts": [
                { "name": "a", "geom": "ball", "parameters": [0.02] },
                { "name": "b", "geom": "cube", "parameters": [0.02, 0.02, 0.02], "is_graspable": true }
            ],
            "assembly": { "root": { "attach": { "base": { "ref": "a" }, "part": { "ref": "b" }, "face": "+x", "gap": 0.01 } } }
        })
        .to_string(),
    )
    .unwrap();
    let built = build(&d);
    assert_eq!(built.report.topology.components, 2);
    assert!(built.report.problems().iter().any(|p| p.contains("2 separate pieces")));
}

#[test]
fn mesh_parts_without_a_source_fail_with_the_part_path() {
    let d = ToolDesign::from_json(
        &json!({
            "name": "scoop",
            "parts": [
                { "name": "bowl", "geom": "mesh", "prompt": "a small scoop", "parameters": [0.1, 0.06, 0.04] },
                { "name": "stick", "geom": "cylinder", "parameters": [0.01, 0.2], "is_graspable": true }
            ],
            "assembly": { "root": { "union": [{ "ref": "bowl" }, { "ref": "stick" }] } }
        })
        .to_string(),
    )
    .unwrap();
    let e = tool::build(&d, &NoMeshSource, &BuildOptions::default()).unwrap_err().to_string();
    assert!(e.starts_with("parts[0]:") && e.contains("a small scoop"), "{e}");
}

#[test]
fn rotate_to_align_and_subtract_through_named_nodes() {
    // A tube stood on its side by rotate_to_align (its 0.2 m length to X), used twice.
    let d = ToolDesign::from_json(
        &json!({
            "name": "double tube",
            "parts": [
                { "name": "t", "geom": "tube", "parameters": [0.02, 0.2, 0.004], "is_graspable": true },
                { "name": "plug", "geom": "cylinder", "parameters": [0.016, 0.01] }
            ],
            "assembly": {
                "nodes": { "lying": { "rotate_to_align": { "of": { "ref": "t" } } } },
                "root": { "union": [
                    { "ref": "lying" },
                    { "move": { "offset": [0, 0, 0.04], "of": { "ref": "lying" } } },
                    { "move": { "offset": [0, 0, 0.02], "of": { "rotate": { "euler": [0, 90, 0], "of": { "ref": "plug" } } } } }
                ] }
            }
        })
        .to_string(),
    )
    .unwrap();
    let built = build(&d);
    let e = built.report.aabb.max - built.report.aabb.min;
    assert!((e.x - 0.2).abs() < 2e-3 && (e.z - 0.08).abs() < 2e-3, "{e}");
    // The plug bridges the two tubes, so the tool is one piece.
    assert_eq!(built.report.topology.components, 1, "{:?}", built.report.topology);
}

/// A stand-in text-to-3D source: whatever the prompt, an off-centre ball of the wrong size.
struct BallSource;

impl tool::MeshSource for BallSource {
    fn mesh_for(&self, _prompt: &str) -> Result<geometry::Mesh, String> {
        use geometry::glam::DVec3;
        Ok(geometry::Primitive::Ball { radius: 0.7 }
            .mesh(64)
            .translated(DVec3::new(3.0, -2.0, 1.0)))
    }
}

#[test]
fn mesh_parts_are_centred_and_scaled_to_their_box() {
    let d = ToolDesign::from_json(
        &json!({
            "name": "knob",
            "parts": [
                { "name": "knob", "geom": "mesh", "prompt": "a round knob", "parameters": [0.04, 0.03, 0.02] },
                { "name": "stick", "geom": "cube", "parameters": [0.01, 0.01, 0.1], "is_graspable": true }
            ],
            "assembly": { "root": { "attach": { "base": { "ref": "stick" }, "part": { "ref": "knob" }, "face": "+z", "gap": -0.002 } } }
        })
        .to_string(),
    )
    .unwrap();
    let built = tool::build(&d, &BallSource, &BuildOptions::default()).unwrap();
    let knob = built.solid.leaves_of(0)[0].aabb();
    let e = knob.extents();
    assert!(
        (e.x - 0.04).abs() < 1e-9 && (e.y - 0.03).abs() < 1e-9 && (e.z - 0.02).abs() < 1e-9,
        "{e}"
    );
    assert!(knob.center().x.abs() < 1e-9 && knob.center().y.abs() < 1e-9);
    assert!(built.report.problems().is_empty(), "{:?}", built.report.problems());
    // An ellipsoid of those semi-axes, plus the stick, minus where they overlap (small).
    let ellipsoid = 4.0 / 3.0 * PI * 0.02 * 0.015 * 0.01;
    let v = built.report.mass.volume;
    assert!(v > 0.01 * 0.01 * 0.1 + ellipsoid * 0.95 && v < 0.01 * 0.01 * 0.1 + ellipsoid, "{v}");
}

fn design(parts: serde_json::Value, root: serde_json::Value) -> ToolDesign {
    ToolDesign::from_json(
        &json!({ "name": "case", "parts": parts, "assembly": { "root": root } }).to_string(),
    )
    .unwrap()
}

#[test]
fn csg_designs_match_their_analytic_volumes() {
    let cases = [
        (
            "cube minus cylinder",
            design(
                json!([
                    { "name": "block", "geom": "cube", "parameters": [0.1, 0.08, 0.04], "is_graspable": true },
                    { "name": "hole", "geom": "cylinder", "parameters": [0.02, 0.06] }
                ]),
                json!({ "subtract": { "base": { "ref": "block" }, "minus": { "ref": "hole" } } }),
            ),
            0.1 * 0.08 * 0.04 - PI * 0.02 * 0.02 * 0.04,
        ),
        (
            "tube",
            design(
                json!([{ "name": "t", "geom": "tube", "parameters": [0.03, 0.15, 0.004], "is_graspable": true }]),
                json!({ "ref": "t" }),
            ),
            tube(0.03, 0.15, 0.004),
        ),
        (
            "ring",
            design(
                json!([{ "name": "r", "geom": "ring", "parameters": [0.05, 0.012], "is_graspable": true }]),
                json!({ "ref": "r" }),
            ),
            2.0 * PI * PI * 0.05 * 0.006 * 0.006,
        ),
        (
            "touching union",
            design(
                json!([
                    { "name": "a", "geom": "cube", "parameters": [0.05, 0.05, 0.05], "is_graspable": true },
                    { "name": "b", "geom": "cylinder", "parameters": [0.02, 0.05] }
                ]),
                json!({ "union": [
                    { "ref": "a" },
                    { "move": { "offset": [0.05, 0.0, 0.0], "of": { "rotate": { "euler": [0, 90, 0], "of": { "ref": "b" } } } } }
                ] }),
            ),
            0.05f64.powi(3) + PI * 0.02 * 0.02 * 0.05,
        ),
    ];
    for (name, d, exact) in cases {
        let built = build(&d);
        // A ring's curvature costs the most at 3000 faces; the issue's bound is 2 %.
        let r = &built.report;
        assert!(r.problems().is_empty() && r.faces <= 3000, "{name}: {:?}", r.problems());
        let err = (r.mass.volume - exact).abs() / exact;
        assert!(
            err < 0.02,
            "{name}: volume {} vs analytic {exact} ({:.2} %)",
            r.mass.volume,
            err * 100.0
        );
    }
}

/// The placement's scale is the tool's size: the mesh, its volume and its grip follow it
/// (its position and angles are where the scene puts it, not part of the mesh).
#[test]
fn the_placement_scale_sizes_the_built_tool() {
    let design = load("presser");
    let plain = build(&design);
    let mut grown = design.clone();
    grown.placement.scale = [2.0, 1.0, 0.5];
    grown.placement.pos = [0.3, -0.1, 0.2];
    let grown = build(&grown);
    let (a, b) = (plain.report.aabb.extents(), grown.report.aabb.extents());
    assert!((b - a * DVec3::new(2.0, 1.0, 0.5)).abs().max_element() < 1e-3, "{a:?} -> {b:?}");
    let volume = grown.report.mass.volume / plain.report.mass.volume;
    assert!((volume - 1.0).abs() < 0.02, "volume ratio {volume}");
    assert!((grown.grip() - plain.grip() * DVec3::new(2.0, 1.0, 0.5)).length() < 1e-3);
}
