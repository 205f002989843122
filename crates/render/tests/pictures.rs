//! Pictures checked pixel by pixel where the camera's projection says things must be: a
//! unit cube from the front, an L-shaped tool from the top, particles, the grid, scenes from
//! sim specs, rollout GIFs, and byte-identical output for the same input.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::sync::Arc;

use geometry::Primitive;
use glam::{DAffine3, DVec2, DVec3, Vec3};
use render::{Camera, Colour, Image, Object, Particles, Renderer, Scene, View};

const SIZE: u32 = 512;

/// The renderer, or a failure that says what to install.
fn renderer() -> Renderer {
    Renderer::new().unwrap_or_else(|e| panic!("{e}"))
}

fn close(a: [u8; 3], b: [u8; 3]) -> bool {
    a.iter().zip(&b).all(|(x, y)| x.abs_diff(*y) <= 1)
}

fn is_background(img: &Image, p: DVec2) -> bool {
    close(img.rgb(p.x as u32, p.y as u32), Colour::BACKGROUND.0)
}

/// Which of red, green or blue clearly dominates the pixel, if one does.
fn hue(img: &Image, p: DVec2) -> Option<usize> {
    let c = img.rgb(p.x as u32, p.y as u32).map(i32::from);
    (0..3).find(|&k| (0..3).all(|j| j == k || c[k] > c[j] + 40))
}

const RED: usize = 0;
const BLUE: usize = 2;

fn cube_scene(colour: Colour) -> Scene {
    let cube = Arc::new(Primitive::Cube { size: [1.0; 3] }.mesh(8));
    Scene {
        objects: vec![Object::new("cube", cube, DAffine3::IDENTITY, colour)],
        particles: vec![],
        grid: false,
    }
}

fn build(json: &str) -> tool::BuiltTool {
    let design = tool::ToolDesign::from_json(json).unwrap();
    tool::build(&design, &tool::NoMeshSource, &tool::BuildOptions::default()).unwrap()
}

fn asset(name: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(name);
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn a_unit_cube_from_the_front_fills_its_projection_and_nothing_else() {
    let r = renderer();
    let scene = cube_scene(Colour([200, 40, 40]));
    let cam = Camera::fit(View::Front, &scene.aabb(), 1.0);
    let img = r.render(&scene, &cam, SIZE, SIZE).unwrap();
    // The front face's corners where the projection puts them.
    let lo = cam.project(DVec3::new(-0.5, -0.5, -0.5), SIZE, SIZE).unwrap();
    let hi = cam.project(DVec3::new(0.5, -0.5, 0.5), SIZE, SIZE).unwrap();
    let (x0, x1, y0, y1) = (lo.x.min(hi.x), lo.x.max(hi.x), lo.y.min(hi.y), lo.y.max(hi.y));
    // The fit leaves a 10 % margin: the cube spans 80 % of the picture, centred.
    assert!(((x1 - x0) / f64::from(SIZE) - 0.8).abs() < 0.01, "{x0}..{x1}");
    assert!(((x0 + x1) / 2.0 - 256.0).abs() < 0.5 && ((y0 + y1) / 2.0 - 256.0).abs() < 0.5);

    assert!(is_background(&img, DVec2::new(3.0, 3.0)), "{:?}", img.rgb(3, 3));
    assert!(is_background(&img, DVec2::new(508.0, 300.0)));
    let centre = DVec2::splat(256.0);
    assert_eq!(hue(&img, centre), Some(RED), "{:?}", img.rgb(256, 256));
    // Each edge within 2 px: cube 2 px inside it, background 2 px outside, along the edge.
    for t in [0.1, 0.5, 0.9] {
        let x = x0 + t * (x1 - x0);
        let y = y0 + t * (y1 - y0);
        for (inside, outside) in [
            (DVec2::new(x0 + 2.0, y), DVec2::new(x0 - 2.0, y)),
            (DVec2::new(x1 - 2.0, y), DVec2::new(x1 + 2.0, y)),
            (DVec2::new(x, y0 + 2.0), DVec2::new(x, y0 - 2.0)),
            (DVec2::new(x, y1 - 2.0), DVec2::new(x, y1 + 2.0)),
        ] {
            assert_eq!(hue(&img, inside), Some(RED), "inside at {inside}");
            assert!(is_background(&img, outside), "outside at {outside}");
        }
    }
}

/// An L of two boxes: `long` along X (graspable), `short` along Y at the -X end.
const L_TOOL: &str = r#"{
  "name": "ell",
  "parts": [
    { "name": "long", "geom": "cube", "parameters": [0.2, 0.04, 0.02], "is_graspable": true },
    { "name": "short", "geom": "cube", "parameters": [0.04, 0.12, 0.02] }
  ],
  "assembly": { "root": { "attach": { "base": { "ref": "long" }, "part": { "ref": "short" },
    "face": "-x", "align": ["min", "center"] } } }
}"#;

#[test]
fn the_top_view_of_an_l_shaped_tool_shows_the_l_with_its_handle_coloured() {
    let r = renderer();
    let built = build(L_TOOL);
    let mut scene = render::tools::tool_scene(&built);
    scene.grid = false;
    let cam = Camera::fit(View::Top, &scene.aabb(), 1.0);
    let img = r.render(&scene, &cam, SIZE, SIZE).unwrap();
    // Points in the tool frame (long: x -0.1..0.1, y -0.02..0.02; short: x -0.14..-0.1,
    // y -0.02..0.1), where the scene put them.
    let pose = scene.objects[0].pose;
    let at = |x: f64, y: f64| {
        cam.project(pose.transform_point3(DVec3::new(x, y, 0.02)), SIZE, SIZE).unwrap()
    };
    // (point, what must be there: Some(hue) for the tool's colours, None for background)
    let cases = [
        ((0.05, 0.0), Some(RED)),     // the long arm, graspable: orange
        ((-0.08, 0.0), Some(RED)),    // the long arm near the corner
        ((-0.12, 0.07), Some(BLUE)),  // the short arm: the tool's blue
        ((-0.12, -0.01), Some(BLUE)), // the corner itself
        ((0.05, 0.07), None),         // the missing corner of the L
        ((0.0, 0.05), None),
    ];
    for ((x, y), want) in cases {
        let p = at(x, y);
        match want {
            Some(h) => assert_eq!(
                hue(&img, p),
                Some(h),
                "({x}, {y}) at {p}: {:?}",
                img.rgb(p.x as u32, p.y as u32)
            ),
            None => assert!(is_background(&img, p), "({x}, {y}) at {p} is background"),
        }
    }
}

#[test]
fn the_same_design_renders_to_the_same_bytes() {
    let built = build(&asset("tools/presser.json"));
    let scene = render::tools::tool_scene(&built);
    let png =
        |r: &Renderer, view| r.render_view(&scene, view, SIZE, SIZE).unwrap().to_png().unwrap();
    let first = renderer();
    let a = png(&first, View::Iso);
    assert_eq!(a, png(&first, View::Iso), "twice with one renderer");
    assert_eq!(a, png(&renderer(), View::Iso), "with a second renderer");
    assert_ne!(a, png(&first, View::IsoBack), "another view differs");
}

#[test]
fn particles_are_spheres_of_their_radius_hidden_behind_what_is_in_front() {
    let r = renderer();
    let ball = Particles {
        name: "blob".into(),
        positions: vec![Vec3::ZERO],
        radius: 0.3,
        colour: Colour([40, 60, 210]),
    };
    let mut scene = Scene { objects: vec![], particles: vec![ball], grid: false };
    // Fit to a box larger than the ball, so its outline is well inside the picture.
    let bounds = geometry::Aabb::new(DVec3::splat(-0.6), DVec3::splat(0.6));
    let cam = Camera::fit(View::Front, &bounds, 1.0);
    let img = r.render(&scene, &cam, SIZE, SIZE).unwrap();
    let c = cam.project(DVec3::ZERO, SIZE, SIZE).unwrap();
    let rim = cam.project(DVec3::new(0.3, 0.0, 0.0), SIZE, SIZE).unwrap().x - c.x;
    assert_eq!(hue(&img, c), Some(BLUE));
    for d in [DVec2::X, DVec2::NEG_X, DVec2::Y, DVec2::NEG_Y] {
        assert_eq!(hue(&img, c + d * (rim - 2.0)), Some(BLUE), "inside the rim towards {d}");
        assert!(is_background(&img, c + d * (rim + 2.0)), "outside the rim towards {d}");
    }
    // A red cube between the camera (at -Y) and the ball hides its centre.
    let cube = Arc::new(Primitive::Cube { size: [0.2; 3] }.mesh(8));
    let front = DAffine3::from_translation(DVec3::new(0.0, -0.45, 0.0));
    scene.objects.push(Object::new("cube", cube, front, Colour([200, 40, 40])));
    let img = r.render(&scene, &cam, SIZE, SIZE).unwrap();
    assert_eq!(hue(&img, c), Some(RED));
    assert_eq!(hue(&img, c + DVec2::X * (rim - 4.0)), Some(BLUE));
}

#[test]
fn the_grid_draws_centimetre_lines_on_the_ground_under_a_small_tool() {
    let r = renderer();
    let built = build(&asset("tools/presser.json"));
    let scene = render::tools::tool_scene(&built);
    let cam = Camera::fit(View::Top, &scene.aabb(), 1.0);
    let img = r.render(&scene, &cam, SIZE, SIZE).unwrap();
    // Along a row off the tool, every centimetre crosses a line darker than the plane.
    let y = 8.0;
    let x_at = |x: f64| cam.project(DVec3::new(x, 0.0, 0.0), SIZE, SIZE).unwrap().x;
    let luma = |x: f64| img.rgb(x as u32, y as u32).iter().map(|&c| u32::from(c)).sum::<u32>();
    let mut lines = 0;
    for cm in -5..=5 {
        let on = x_at(f64::from(cm) * 0.01);
        let between = x_at((f64::from(cm) + 0.5) * 0.01);
        assert!(luma(on) + 15 < luma(between), "a line at {cm} cm ({on} px)");
        lines += 1;
    }
    assert_eq!(lines, 11);
    assert!(!is_background(&img, DVec2::new(x_at(0.005), y)), "the plane is not the background");
}

#[test]
fn a_sim_scene_shows_its_objects_the_arm_and_a_placed_tool() {
    let r = renderer();
    let spec = sim::SceneSpec::from_json(&asset("scenes/pick_and_place.scene.json")).unwrap();
    let template = render::scenes::SceneTemplate::from_spec(&spec, &|_| None).unwrap();
    let scene = template.initial();
    let names: Vec<&str> = scene.objects.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["cube", "pad", "robot"]);
    assert!(scene.aabb().max.z > 0.5, "the arm stands up");
    let cam = Camera::fit(View::Top, &scene.aabb(), 1.0);
    let img = r.render(&scene, &cam, SIZE, SIZE).unwrap();
    // The cube (the first free object, red) at (0.5, -0.1), seen from above.
    let p = cam.project(DVec3::new(0.5, -0.1, 0.05), SIZE, SIZE).unwrap();
    assert_eq!(hue(&img, p), Some(RED), "{:?}", img.rgb(p.x as u32, p.y as u32));

    // A tool placed by its design: the presser's handle shows where its placement says.
    let design = tool::ToolDesign::from_json(&asset("tools/presser.json")).unwrap();
    let built = build(&asset("tools/presser.json"));
    let pose = render::tools::placement_pose(&design.placement);
    let scene = template.with_objects(render::tools::tool_objects(&built, pose)).initial();
    let img = r.render(&scene, &cam, SIZE, SIZE).unwrap();
    let top = pose.transform_point3(built.mesh.aabb().center());
    let p = cam.project(top, SIZE, SIZE).unwrap();
    assert_eq!(hue(&img, p), Some(RED), "the orange handle at {p}");
    let p = cam.project(pose.transform_point3(DVec3::new(0.05, 0.05, 0.0)), SIZE, SIZE).unwrap();
    assert_eq!(hue(&img, p), Some(BLUE), "the blue board at {p}");
}

#[test]
fn a_rollout_gif_has_every_nth_frame_and_shows_the_motion() {
    let r = renderer();
    let spec = sim::SceneSpec::from_json(
        r#"{
          "objects": [{ "name": "box", "shape": { "kind": "box", "size": [0.05, 0.05, 0.05] },
                        "pos": [0.0, 0.0, 0.3] }],
          "mpm": { "lo": [-0.1, -0.1, 0.0], "hi": [0.1, 0.1, 0.2], "dx": 0.01,
                   "bodies": [{ "material": "dough", "lo": [0.03, -0.02, 0.0], "hi": [0.07, 0.02, 0.04] }] }
        }"#,
    )
    .unwrap();
    let template = render::scenes::SceneTemplate::from_spec(&spec, &|_| None).unwrap();
    let mut world = sim::World::new(&spec).unwrap();
    let mut frames = vec![template.snapshot(&world)];
    for _ in 0..20 {
        world.step();
        frames.push(template.snapshot(&world));
    }
    let z = |s: &Scene| s.objects[0].pose.translation.z;
    assert!(z(&frames[20]) < z(&frames[0]) - 0.05, "the box falls in the snapshots");
    assert_eq!(frames[0].particle_count(), 4 * 4 * 4 * 8, "the dough block's particles");

    let gif = render::rollout_gif(&r, &frames, View::Front, 10, 128, 100).unwrap();
    use image::AnimationDecoder;
    let decoded: Vec<image::Frame> = image::codecs::gif::GifDecoder::new(std::io::Cursor::new(gif))
        .unwrap()
        .into_frames()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(decoded.len(), 3, "frames 0, 10 and 20");
    assert_eq!(decoded[0].buffer().dimensions(), (128, 128));
    assert_ne!(decoded[0].buffer(), decoded[2].buffer(), "the box moved");
    assert!(render::rollout_gif(&r, &[], View::Front, 10, 128, 100).is_err());
}

#[test]
fn sizes_outside_the_limits_are_errors() {
    let r = renderer();
    let scene = cube_scene(Colour::TOOL);
    for (w, h) in [(0, 10), (10, 0), (5000, 10)] {
        let err = r.render_view(&scene, View::Iso, w, h).unwrap_err();
        assert!(err.to_string().contains("outside 1..="), "{err}");
    }
    let img = r.render_view(&scene, View::Iso, 300, 200).unwrap();
    assert_eq!((img.width, img.height, img.rgba.len()), (300, 200, 300 * 200 * 4));
}

#[test]
fn an_empty_scene_renders_the_background() {
    let r = renderer();
    let scene = Scene { grid: false, ..Scene::default() };
    let img = r.render_view(&scene, View::Front, 16, 16).unwrap();
    assert!(img.rgba.chunks(4).all(|p| close([p[0], p[1], p[2]], Colour::BACKGROUND.0)));
}
