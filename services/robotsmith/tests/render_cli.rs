//! `robotsmith render` and `bench render` as a user runs them: the files they write, and
//! their errors.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn robotsmith(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_robotsmith")).args(args).output().expect("the binary runs")
}

fn asset(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(path)
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn png_size(path: &Path) -> (u32, u32) {
    let img = render::Image::from_png(&std::fs::read(path).unwrap()).unwrap();
    (img.width, img.height)
}

const VIEWS: [&str; 5] = ["front", "side", "top", "iso", "iso_back"];

#[test]
fn render_tool_writes_the_five_views_and_a_contact_sheet() {
    let out = tempfile::tempdir().unwrap();
    let design = asset("tools/hook.json");
    let o = robotsmith(&[
        "render",
        "tool",
        design.to_str().unwrap(),
        "--out",
        out.path().to_str().unwrap(),
        "--size",
        "256",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for view in VIEWS {
        assert_eq!(png_size(&out.path().join(format!("{view}.png"))), (256, 256), "{view}");
    }
    let (w, h) = png_size(&out.path().join("sheet.png"));
    assert!(w > 3 * 256 && h > 2 * 256, "three by two tiles: {w}x{h}");
    let names: Vec<String> = std::fs::read_dir(out.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 6, "no partial files are left: {names:?}");
}

#[test]
fn render_scene_places_the_tool_in_a_sim_scene() {
    let out = tempfile::tempdir().unwrap();
    let o = robotsmith(&[
        "render",
        "scene",
        asset("scenes/pick_and_place.scene.json").to_str().unwrap(),
        "--tool",
        asset("tools/presser.json").to_str().unwrap(),
        "--out",
        out.path().to_str().unwrap(),
        "--size",
        "128",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for view in VIEWS {
        assert_eq!(png_size(&out.path().join(format!("{view}.png"))), (128, 128), "{view}");
    }
    assert!(out.path().join("sheet.png").is_file());
}

#[test]
fn render_errors_name_the_file_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o =
        robotsmith(&["render", "tool", "/nonexistent/tool.json", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("failed to read /nonexistent/tool.json"),
        "{}",
        text(&o.stderr)
    );
    let scene = dir.path().join("bad.scene.json");
    std::fs::write(&scene, r#"{"objects": [{"name": "a", "shape": {"kind": "box", "size": [0, 1, 1]}, "pos": [0, 0, 0]}]}"#)
        .unwrap();
    let o =
        robotsmith(&["render", "scene", scene.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("objects[0].shape"), "{}", text(&o.stderr));
    assert!(!out.exists());
}

#[test]
fn bench_render_prints_time_per_view_and_the_particle_scene() {
    let o = robotsmith(&[
        "bench",
        "render",
        "--repeat",
        "1",
        "--size",
        "128",
        "--particles",
        "2000",
        "--json",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    for view in VIEWS {
        assert!(stdout.contains(&format!("  {view} ")), "{stdout}");
    }
    let last: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert!(last["five_views_s"].as_f64().unwrap() > 0.0);
    assert_eq!(last["particles"], 2000);
    assert_eq!(last["faces"].as_u64().unwrap(), 3000);
}
