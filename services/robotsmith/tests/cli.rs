//! The `robotsmith` binary as a user runs it: tool build, tool schema, the benches, run.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn robotsmith(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_robotsmith")).args(args).output().expect("the binary runs")
}

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/tools").join(name)
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// `robotsmith tool build DESIGN --out OUT [EXTRA...]`.
fn tool_build(design: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["tool", "build", design.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    robotsmith(&args)
}

#[test]
fn tool_build_writes_printable_files_for_every_example() {
    for name in ["presser", "funnel", "hook"] {
        let out = tempfile::tempdir().unwrap();
        let design = asset(&format!("{name}.json"));
        let o = tool_build(&design, out.path(), &[]);
        assert!(o.status.success(), "{name}: {}", text(&o.stderr));
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.path().join("report.json")).unwrap())
                .unwrap();
        assert_eq!(report["topology"]["watertight"], true, "{name}");
        assert_eq!(report["topology"]["components"], 1, "{name}");
        assert!(report["faces"].as_u64().unwrap() <= 3000, "{name}");
        assert!(
            report["parameters"].as_array().unwrap().len() >= 9,
            "{name}: parameters are listed"
        );
        // What was written is what was reported: re-read the STL and the OBJ.
        let stl = geometry::io::load(&out.path().join("tool.stl")).unwrap();
        let obj = geometry::io::load(&out.path().join("tool.obj")).unwrap();
        let topo = geometry::topology(&stl);
        assert!(topo.watertight && topo.components == 1, "{name}: {topo:?}");
        assert_eq!(obj.face_count() as u64, report["faces"].as_u64().unwrap());
        let volume = report["mass"]["volume"].as_f64().unwrap();
        assert!((stl.volume() - volume).abs() / volume < 1e-4, "{name}");
        assert!((obj.volume() - volume).abs() / volume < 1e-6, "{name}");
        let glb = geometry::io::load(&out.path().join("tool.glb")).unwrap();
        assert_eq!(glb.face_count() as u64, report["faces"].as_u64().unwrap(), "{name}");
        let urdf = urdf_rs::read_file(out.path().join("tool.urdf")).unwrap();
        let mass = report["mass"]["mass"].as_f64().unwrap();
        assert!((urdf.links[0].inertial.mass.value - mass).abs() < 1e-9, "{name}: PLA mass");
    }
}

#[test]
fn a_bad_design_fails_with_the_path_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let design = dir.path().join("bad.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(asset("presser.json")).unwrap()).unwrap();
    v["parts"][0]["is_graspable"] = serde_json::json!(true);
    v["parts"][1]["parameters"][0] = serde_json::json!(-0.01);
    std::fs::write(&design, v.to_string()).unwrap();
    let out = dir.path().join("out");
    let o = tool_build(&design, &out, &[]);
    assert!(!o.status.success());
    let err = text(&o.stderr);
    assert!(
        err.contains("parts[1].is_graspable") && err.contains("parts[1].parameters[0]"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written for a bad design");
}

#[test]
fn a_design_that_falls_apart_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let design = dir.path().join("apart.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(asset("presser.json")).unwrap()).unwrap();
    v["assembly"]["root"]["attach"]["gap"] = serde_json::json!(0.01);
    std::fs::write(&design, v.to_string()).unwrap();
    let out = dir.path().join("out");
    let o = tool_build(&design, &out, &[]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("2 separate pieces"), "{}", text(&o.stderr));
    assert!(!out.join("tool.stl").exists());
}

#[test]
fn unreadable_and_malformed_files_are_clear_errors() {
    let o = robotsmith(&["tool", "build", "/nonexistent/design.json", "--out", "/tmp/x"]);
    assert!(
        !o.status.success() && text(&o.stderr).contains("failed to read /nonexistent/design.json")
    );
    let dir = tempfile::tempdir().unwrap();
    let design = dir.path().join("broken.json");
    std::fs::write(&design, "{\"name\": \"x\", \"parts\": [}").unwrap();
    let o = tool_build(&design, dir.path(), &[]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("not valid JSON"), "{}", text(&o.stderr));
}

#[test]
fn tool_schema_prints_the_json_schema() {
    let o = robotsmith(&["tool", "schema"]);
    assert!(o.status.success());
    let schema: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(schema["title"], "ToolDesign");
    assert!(schema["properties"]["parts"].is_object());
}

#[test]
fn tool_params_lists_the_optimisable_scalars() {
    let o = robotsmith(&["tool", "params", asset("funnel.json").to_str().unwrap()]);
    assert!(o.status.success());
    let out = text(&o.stdout);
    assert!(out.contains("parts.handle.sx") && out.contains("placement.scale[2]"), "{out}");
}

#[test]
fn bench_geometry_prints_stage_times_and_exports_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let o = robotsmith(&[
        "bench",
        "geometry",
        "--repeat",
        "1",
        "--json",
        "--export",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    let last: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert!(last["stages"]["total_s"].as_f64().unwrap() > 0.0);
    assert!(last["faces"].as_u64().unwrap() <= 3000);
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("plan.json")).unwrap()).unwrap();
    let steps = plan["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 5, "outer, inner, spout, collar, handle");
    assert_eq!(steps[1]["op"], "sub");
    for s in steps {
        assert!(dir.path().join(s["mesh"].as_str().unwrap()).is_file());
    }
}

#[test]
fn out_of_range_build_flags_are_refused_by_name() {
    let design = asset("hook.json");
    let unused = Path::new("/tmp/unused");
    let o = tool_build(&design, unused, &["--resolution", "4096"]);
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("--resolution must be within 16..=512, got 4096"),
        "{}",
        text(&o.stderr)
    );
    let o = tool_build(&design, unused, &["--faces", "3"]);
    assert!(text(&o.stderr).contains("--faces must be within"), "{}", text(&o.stderr));
}

#[test]
fn bench_rigid_prints_steps_per_second_and_the_ratio_to_genesis() {
    let o = robotsmith(&["bench", "rigid", "--seconds", "0.2", "--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("x Genesis CPU"), "{stdout}");
    let last: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert!(last["steps_per_s"].as_f64().unwrap() > 0.0);
    let bad = robotsmith(&["bench", "rigid", "--dt", "1.0"]);
    assert!(!bad.status.success() && text(&bad.stderr).contains("dt"), "{}", text(&bad.stderr));
}

#[test]
fn sim_run_prints_statuses_and_poses_and_writes_the_rollout() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes");
    let out = tempfile::tempdir().unwrap();
    let o = robotsmith(&[
        "sim",
        "run",
        scenes.join("pick_and_place.scene.json").to_str().unwrap(),
        scenes.join("pick_and_place.actions.json").to_str().unwrap(),
        "--out",
        out.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert_eq!(stdout.matches("  ok  ").count(), 4, "{stdout}");
    assert!(stdout.contains("cube") && stdout.contains("pad"), "{stdout}");
    let rollout: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("rollout.json")).unwrap()).unwrap();
    assert!(rollout["trajectory"].as_array().unwrap().len() > 100);
    // A scene whose object is a tool design, built on the fly and grasped.
    let o = robotsmith(&[
        "sim",
        "run",
        scenes.join("hook.scene.json").to_str().unwrap(),
        scenes.join("hook.actions.json").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout).matches("  ok  ").count(), 3, "{}", text(&o.stdout));
    let bad = tempfile::tempdir().unwrap();
    let broken = bad.path().join("actions.json");
    std::fs::write(&broken, r#"[{"fly": {}}]"#).unwrap();
    let o = robotsmith(&[
        "sim",
        "run",
        scenes.join("pick_and_place.scene.json").to_str().unwrap(),
        broken.to_str().unwrap(),
    ]);
    assert!(
        !o.status.success() && text(&o.stderr).contains("not a valid action list"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn bench_mpm_prints_rates_bytes_and_ratios() {
    let o = robotsmith(&["bench", "mpm", "--seconds", "0.01"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    // Five scenes, on one thread and then on two.
    assert_eq!(stdout.matches("dough ").count(), 6, "{stdout}");
    assert_eq!(stdout.matches("liquid ").count(), 4, "{stdout}");
    assert!(stdout.contains('x'), "{stdout}");
}

#[test]
fn bench_fluid_prints_both_scenes_at_both_sizes_and_refuses_a_bad_duration() {
    let o = robotsmith(&["bench", "fluid", "--seconds", "0.01"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert_eq!(stdout.matches("dam break ").count(), 2, "{stdout}");
    assert_eq!(stdout.matches("pour ").count(), 2, "{stdout}");
    // The dam break at 4 mm is the Genesis re-measure's block and carries the ratio.
    assert!(stdout.contains("10648") && stdout.contains("x\n"), "{stdout}");
    let o = robotsmith(&["bench", "fluid", "--seconds", "0"]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("--seconds must be within (0, 60]"), "{}", text(&o.stderr));
}

#[test]
fn run_designs_plans_and_scores_flatten_dough() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // No generations: the offline designer's tool and the offline planner's plan, scored
    // once in simulation.
    let status = Command::new(env!("CARGO_BIN_EXE_robotsmith"))
        .args(["run", "flatten_dough", "--generations", "0", "--no-render", "--out"])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    for file in [
        "tool.stl",
        "tool.obj",
        "tool.glb",
        "tool.urdf",
        "design.json",
        "plan.json",
        "best_plan.json",
        "scores.csv",
        "scores.svg",
    ] {
        assert!(out.join(file).is_file(), "no {file}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["designer"], "offline");
    let p = summary["initial_score"]["p"].as_f64().unwrap();
    let h = summary["initial_score"]["parts"]["height"].as_f64().unwrap();
    assert!(p > 0.8 && h < 0.03, "the press left the dough {h} m high (P = {p}): {summary}");
    let mesh = geometry::io::load(&out.join("tool.stl")).unwrap();
    assert!(mesh.triangles.len() > 12);
    // The exports: the GLB holds the same mesh; the URDF names the OBJ beside it and gives
    // the tool the mass the task does.
    let glb = geometry::io::load(&out.join("tool.glb")).unwrap();
    assert_eq!(glb.face_count(), mesh.face_count());
    let urdf = urdf_rs::read_file(out.join("tool.urdf")).unwrap();
    let task = tasks::TaskSpec::builtin("flatten_dough").unwrap();
    assert!((urdf.links[0].inertial.mass.value - task.tool.mass).abs() < 1e-12);
    match &urdf.links[0].visual[0].geometry {
        urdf_rs::Geometry::Mesh { filename, .. } => assert!(out.join(filename).is_file()),
        other => panic!("{other:?}"),
    }
    assert_eq!(urdf.joints[0].child.link, "handle");
}

#[test]
fn run_refuses_an_unknown_task() {
    let output =
        Command::new(env!("CARGO_BIN_EXE_robotsmith")).args(["run", "juggle"]).output().unwrap();
    assert!(!output.status.success());
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(err.contains("no built-in task 'juggle'"), "{err}");
}

/// `run --method` runs a row of the paper's tables as the job: the ablation without the
/// optimiser scores its start once and searches nothing; an unknown method is refused by
/// name before any work.
#[test]
fn run_takes_a_method_and_refuses_an_unknown_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = robotsmith(&[
        "run",
        "reach",
        "--method",
        "no_optimiser",
        "--no-render",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["method"], "no_optimiser");
    assert_eq!(summary["initial_score"], summary["best_score"]);
    assert!(summary["initial_score"]["p"].as_f64().unwrap() > 0.8, "{summary}");
    let scores = std::fs::read_to_string(out.join("scores.csv")).unwrap();
    assert_eq!(scores, "generation,candidate,score\n", "no generation was searched");
    let bad = robotsmith(&["run", "reach", "--method", "best"]);
    assert!(!bad.status.success());
    assert!(text(&bad.stderr).contains("unknown method 'best'"), "{}", text(&bad.stderr));
}

/// The offline start of lift_piggy, traced: the key goes into the coin slot, turns under
/// it and lifts the bank past 30 cm, and the trace shows the bank rising with it.
#[test]
fn sim_task_traces_lift_piggy_lifting_the_bank_by_its_slot() {
    let o = robotsmith(&["sim", "task", "lift_piggy", "--trace", "2"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(out.contains("score 1.000 (success)"), "{out}");
    let rows: Vec<Vec<&str>> =
        out.lines().map(|l| l.split_whitespace().collect::<Vec<_>>()).collect();
    let z = |who: &str| -> Vec<f64> {
        rows.iter()
            .filter(|r| r.len() == 7 && r[1] == who)
            .map(|r| r[4].parse::<f64>().unwrap())
            .collect()
    };
    let (piggy, tool, tcp) = (z("piggy"), z("tool"), z("tcp"));
    assert!(piggy.len() > 10 && piggy.len() == tool.len() && tool.len() == tcp.len(), "{out}");
    assert!(piggy[0].abs() < 1e-3 && *piggy.last().unwrap() > 0.3, "{piggy:?}");

    let o = robotsmith(&["sim", "task", "lift_piggy", "--trace", "0"]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("--trace must be at least 0.01 s"), "{}", text(&o.stderr));
}

/// The gripper alone's rollout draws its scene without the designed tool (the renders
/// once asked for the tool's mesh in a scene that has none, and failed).
#[test]
fn sim_task_draws_the_no_tool_rollout() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("no_tool");
    let o = robotsmith(&[
        "sim",
        "task",
        "lift_piggy",
        "--method",
        "no_tool",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for file in ["rollout.gif", "rollout_sheet.png", "renders/scene_end/front.png"] {
        assert!(out.join(file).is_file(), "{file} missing: {}", text(&o.stdout));
    }
}

#[test]
fn bench_tasks_runs_tasks_side_by_side_and_writes_them_in_the_order_asked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench");
    // Two rigid tasks, the start of ours alone: one rollout each, on two threads.
    let o = robotsmith(&[
        "bench",
        "tasks",
        "--quick",
        "--tasks",
        "hold_phone,reach",
        "--methods",
        "no_optimiser",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let trials = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    let rows: Vec<&str> = trials.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{trials}");
    assert!(rows[0].starts_with("hold_phone,no_optimiser,0,"), "{trials}");
    assert!(rows[1].starts_with("reach,no_optimiser,0,"), "{trials}");
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    let header = table.lines().find(|l| l.starts_with("| method")).unwrap();
    assert!(header.find("hold_phone").unwrap() < header.find("reach").unwrap(), "{header}");
    // Each start was scored: hold_phone's stand holds the phone (P 0.85 at this commit).
    let best: f64 = rows[0].split(',').nth(4).unwrap().parse().unwrap();
    assert!(best > 0.8, "{trials}");
    let bad = robotsmith(&["bench", "tasks", "--quick", "--tasks", "nope"]);
    assert!(!bad.status.success());
    assert!(text(&bad.stderr).contains("--tasks"), "{}", text(&bad.stderr));
}

#[test]
fn bench_tasks_runs_the_baselines_offline_and_says_what_each_picked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench");
    let o = robotsmith(&[
        "bench",
        "tasks",
        "--quick",
        "--tasks",
        "reach",
        "--methods",
        "retrieval,meshy,no_text_to_3d",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", text(&o.stderr));
    assert!(stdout.contains("retrieved 'hook'"), "{stdout}");
    assert!(stdout.contains("offline shapes: 'a tool for reach the cube"), "{stdout}");
    let trials = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    let methods: Vec<&str> = trials.lines().skip(1).map(|l| l.split(',').nth(1).unwrap()).collect();
    assert_eq!(methods, ["retrieval", "meshy", "no_text_to_3d"], "{trials}");
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    for label in ["| Retrieval |", "| Meshy (offline shapes) |", "| Ours w/o text-to-3D |"] {
        assert!(table.contains(label), "{label} in\n{table}");
    }
    // Ours without text-to-3D is ours offline (the rake reaches the cube); the everyday
    // hook is 30 cm, too short to reach it.
    let best = |m: &str| -> f64 {
        let row = trials.lines().find(|l| l.split(',').nth(1) == Some(m)).unwrap();
        row.split(',').nth(4).unwrap().parse().unwrap()
    };
    assert!(best("no_text_to_3d") > 0.9, "{trials}");
    assert!(best("retrieval") < best("no_text_to_3d"), "{trials}");
}

#[test]
fn migrate_applies_the_schema_once_and_refuses_a_bad_url() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite:{}", dir.path().join("store.db").display());
    for _ in 0..2 {
        let o = robotsmith(&["migrate", "--database-url", &url]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(
            text(&o.stdout).contains("migrations applied (sqlite backend)"),
            "{}",
            text(&o.stdout)
        );
    }
    let o = robotsmith(&["migrate", "--database-url", "mysql://nope"]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("neither sqlite:PATH nor postgres://"), "{}", text(&o.stderr));
}

#[test]
fn bench_queue_prints_claims_per_second_for_each_worker_count_on_both_backends() {
    let dir = tempfile::tempdir().unwrap();
    let sqlite = format!("sqlite:{}", dir.path().join("q.db").display());
    for url in [sqlite.as_str(), "postgres://postgres@127.0.0.1:5432/test"] {
        let o = robotsmith(&[
            "bench",
            "queue",
            "--database-url",
            url,
            "--jobs",
            "200",
            "--workers",
            "1,2",
        ]);
        let stdout = text(&o.stdout);
        assert!(o.status.success(), "{url}: {stdout}\n{}", text(&o.stderr));
        let rows: Vec<Vec<f64>> = stdout
            .lines()
            .filter_map(|l| {
                let cols: Vec<f64> = l.split_whitespace().filter_map(|c| c.parse().ok()).collect();
                (cols.len() == 4).then_some(cols)
            })
            .collect();
        assert_eq!(rows.len(), 2, "{stdout}");
        assert_eq!((rows[0][0], rows[1][0]), (1.0, 2.0));
        assert!(rows.iter().all(|r| r[1] > 0.0 && r[2] > 0.0), "{stdout}");
    }
}

#[test]
fn bench_rollouts_splits_each_rollout_by_stage_and_projects_the_budget() {
    let o = robotsmith(&["bench", "rollouts", "--tasks", "lift_bowl", "--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(stdout.contains("projected: the paper's budget (20 x 50)"), "{stdout}");
    let last: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    let row = &last["tasks"][0];
    assert_eq!(row["task"], "lift_bowl");
    // The bowl's convex pieces were made before the rollouts were timed, and timed apart.
    assert!(row["once_per_process_s"].as_f64().unwrap() > 0.0, "{row}");
    assert!(stdout.contains("made once per process"), "{stdout}");
    for which in ["start", "search"] {
        let m = &row[which];
        let wall = m["wall_s"].as_f64().unwrap();
        let stages: Vec<f64> = m["stages"]["seconds"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_f64().unwrap())
            .collect();
        assert_eq!(stages.len(), 9, "{m}");
        // The stages split the rollout's time: never more than it, and most of it.
        let sum: f64 = stages.iter().sum();
        assert!(sum <= wall && sum > 0.5 * wall, "{which}: {sum} of {wall}");
        assert!(stages[5] > 0.0, "{which}: no rigid steps timed: {m}");
        assert!(m["simulated_s"].as_f64().unwrap() > 1.0, "{m}");
        assert!(!m["actions"].as_array().unwrap().is_empty(), "{m}");
    }
    // The offline start lifts the bowl by its lip.
    assert_eq!(row["start"]["score"].as_f64(), Some(1.0), "{row}");
    // The round's goals for a rigid task, and whether this run met them, as its own figures
    // say (the verdict, not the machine's speed, is what is checked here).
    assert_eq!(row["start_goal_s"].as_f64(), Some(0.5), "{row}");
    let start_wall = row["start"]["wall_s"].as_f64().unwrap();
    assert_eq!(row["start_meets_goal"].as_bool(), Some(start_wall < 0.5), "{row}");
    let ratio = row["search_over_start"].as_f64().unwrap();
    assert_eq!(row["search_meets_ratio"].as_bool(), Some(ratio <= 1.5), "{row}");
    assert!(stdout.contains("goals") && stdout.contains("goal under 0.5 s"), "{stdout}");
    assert!(last["projected_s"].as_f64().unwrap() > 0.0);
    let bad = robotsmith(&["bench", "rollouts", "--coarse", "9"]);
    assert!(!bad.status.success());
    assert!(text(&bad.stderr).contains("--coarse must be within [1, 4]"), "{}", text(&bad.stderr));
}

/// The README's first command, `run lift_bowl` at the default budget, on a machine with no
/// Vulkan driver (the loader is pointed at none): it says so before the search, naming the
/// package to install, runs the job to the end and writes every file that needs no
/// renderer; the summary says why there are no pictures.
#[test]
fn the_first_command_runs_to_the_end_without_a_renderer() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let nowhere = dir.path().join("no-driver.json");
    let o = Command::new(env!("CARGO_BIN_EXE_robotsmith"))
        .args(["run", "lift_bowl", "--out", out.to_str().unwrap()])
        .env("VK_ICD_FILENAMES", &nowhere)
        .env("VK_DRIVER_FILES", &nowhere)
        .env("XDG_RUNTIME_DIR", dir.path())
        .output()
        .unwrap();
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", text(&o.stderr));
    let said = stdout.find("renders: none this run").unwrap_or_else(|| panic!("{stdout}"));
    let searched = stdout.find("optimising:").unwrap_or_else(|| panic!("{stdout}"));
    assert!(said < searched, "the missing renderer is said before the search: {stdout}");
    assert!(stdout.contains("mesa-vulkan-drivers"), "{stdout}");
    // Not a terminal: the progress as plain lines, each stage and generation, the time left.
    for line in ["stage 1/5: design", "stage 4/5: optimise", "stage 5/5: report", "s left)"] {
        assert!(stdout.contains(line), "no '{line}' in {stdout}");
    }
    for file in [
        "design.json",
        "plan.json",
        "build_report.json",
        "tool.stl",
        "tool.obj",
        "tool.glb",
        "tool.urdf",
        "best_design.json",
        "best_plan.json",
        "parameters.json",
        "scores.csv",
        "scores.svg",
        "summary.json",
    ] {
        assert!(out.join(file).is_file(), "no {file}");
    }
    assert!(!out.join("renders").exists() && !out.join("rollout.gif").exists());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let renders = summary["renders"].to_string();
    assert!(renders.contains("mesa-vulkan-drivers"), "{renders}");
    let scores = std::fs::read_to_string(out.join("scores.csv")).unwrap();
    assert_eq!(scores.lines().count(), 1 + 2 * 6, "two generations of six: {scores}");
}

/// The same first command where there is an adapter (lavapipe here): the renders, the
/// rollout's GIF and its contact sheet come beside the rest.
#[test]
fn the_first_command_renders_the_tool_and_its_rollout_where_there_is_an_adapter() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = robotsmith(&["run", "lift_bowl", "--out", out.to_str().unwrap()]);
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", text(&o.stderr));
    assert!(stdout.contains("renders on "), "{stdout}");
    for file in ["renders/iso.png", "renders/scene_end/iso.png", "rollout.gif", "rollout_sheet.png"]
    {
        assert!(out.join(file).is_file(), "no {file}: {stdout}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary["renders"].to_string().contains("renders/iso.png"), "{summary}");
}
