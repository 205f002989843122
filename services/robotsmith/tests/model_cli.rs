//! `robotsmith run --designer model` and `robotsmith doctor` as a user runs them, against a
//! scripted OpenAI-compatible server on 127.0.0.1, and with no endpoint or a bad config.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::Path;
use std::process::{Command, Output};

use serde_json::{Value, json};
use testkit::{Canned, Server};

/// The binary with the model settings of this test only: none inherited, the config file
/// looked for in `dir`.
fn robotsmith(dir: &Path, env: &[(&str, &str)], args: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_robotsmith"));
    c.current_dir(dir).args(args).env("XDG_RUNTIME_DIR", "/tmp");
    for (k, _) in std::env::vars() {
        if k.starts_with("ROBOTSMITH_") || k == "OPENAI_API_KEY" {
            c.env_remove(k);
        }
    }
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A plan in the tool user's flat wire format.
fn wire(plan: &[sim::Action]) -> Value {
    let actions: Vec<Value> = plan
        .iter()
        .map(|a| match a {
            sim::Action::Move { pos, euler } => json!({"kind": "move", "pos": pos, "euler": euler, "obj": null, "speed": null, "align": null}),
            sim::Action::Line { pos, euler, speed } => json!({"kind": "line", "pos": pos, "euler": euler, "obj": null, "speed": speed, "align": null}),
            sim::Action::Grasp { obj, euler, align } => json!({"kind": "grasp", "pos": null, "euler": euler, "obj": obj, "speed": null, "align": align}),
            sim::Action::Release {} => json!({"kind": "release", "pos": null, "euler": null, "obj": null, "speed": null, "align": null}),
        })
        .collect();
    json!({ "actions": actions })
}

#[test]
fn run_with_the_model_designer_scores_the_agents_tool_and_plan() {
    // The model proposes the offline designer's rake and plans it as the offline planner
    // does; the run must score exactly that.
    let task = tasks::TaskSpec::builtin("reach").unwrap();
    let offline =
        pipeline::start(&task, pipeline::Method::Ours, &tool::BuildOptions::default()).unwrap();
    let design = offline.design.unwrap().tool;
    let plan = offline.candidate.plan;
    let server = Server::start(vec![
        Canned::ok(
            json!({"rationale": "A long rake pulls the cube in.", "design": design}).to_string(),
        ),
        Canned::ok(json!({"verdict": "done", "changes": []}).to_string()),
        Canned::ok(wire(&plan).to_string()),
    ]);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let url = server.base_url();
    let o = robotsmith(
        dir.path(),
        &[("ROBOTSMITH_MODEL_BASE_URL", &url), ("ROBOTSMITH_MODEL", "test-vlm")],
        &[
            "run",
            "reach",
            "--designer",
            "model",
            "--generations",
            "0",
            "--no-render",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", text(&o.stderr));
    assert!(stdout.contains("round 1: critic says DONE"), "{stdout}");
    assert!(stdout.contains("3 calls"), "{stdout}");

    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    let summary: Value = serde_json::from_str(&read("summary.json")).unwrap();
    assert_eq!(summary["designer"], "model");
    assert!(summary["rationale"].as_str().unwrap().contains("test-vlm"));
    let p = summary["initial_score"]["p"].as_f64().unwrap();
    assert!(p > 0.9, "the rake's plan reaches the cube: {summary}");
    let written: Vec<sim::Action> = serde_json::from_str(&read("plan.json")).unwrap();
    assert_eq!(written, plan);
    let written: tool::ToolDesign = serde_json::from_str(&read("design.json")).unwrap();
    assert_eq!(written, design);
    // The critic's round, with the five renders it was shown, and the transcript.
    let rounds: Value = serde_json::from_str(&read("critic.json")).unwrap();
    assert_eq!(rounds.as_array().unwrap().len(), 1);
    for view in ["front", "side", "top", "iso", "iso_back"] {
        let png = std::fs::read(out.join(format!("rounds/1/{view}.png"))).unwrap();
        assert_eq!(render::Image::from_png(&png).unwrap().width, 512);
    }
    let requests =
        read("transcript.jsonl").lines().filter(|l| l.contains("\"kind\":\"request\"")).count();
    assert_eq!(requests, 3);
    // The tool user saw the scene with the tool in it.
    let seen = server.requests();
    let last = &seen[2].body["messages"][1]["content"];
    assert!(last.as_array().unwrap().iter().any(|p| p["type"] == "image_url"));
}

#[test]
fn run_with_the_model_designer_and_no_endpoint_says_how_to_configure_one() {
    let dir = tempfile::tempdir().unwrap();
    let o = robotsmith(dir.path(), &[], &["run", "reach", "--designer", "model", "--no-render"]);
    assert!(!o.status.success());
    let err = text(&o.stderr);
    assert!(err.contains("no model endpoint is configured"), "{err}");
    assert!(err.contains("ROBOTSMITH_MODEL_BASE_URL"), "{err}");
}

#[test]
fn doctor_calls_each_role_and_fails_when_the_key_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let o = robotsmith(dir.path(), &[], &["doctor"]);
    assert!(o.status.success());
    assert!(text(&o.stdout).contains("designer: offline"), "{}", text(&o.stdout));

    let ok = || Canned::ok("{\"ok\": true}".into());
    let server = Server::start(vec![ok(), ok(), ok()]);
    std::fs::write(
        dir.path().join("robotsmith.toml"),
        format!(
            "[model]\nbase_url = \"{}\"\nmodel = \"small\"\n\n[roles]\ncritic = \"vision\"\n",
            server.base_url()
        ),
    )
    .unwrap();
    let o = robotsmith(dir.path(), &[], &["doctor"]);
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", text(&o.stderr));
    assert!(stdout.contains("from robotsmith.toml"), "{stdout}");
    assert_eq!(stdout.matches("JSON as asked (strict json_schema)").count(), 3, "{stdout}");
    let seen = server.requests();
    let models: Vec<&str> = seen.iter().map(|r| r.body["model"].as_str().unwrap()).collect();
    assert_eq!(models, ["small", "vision", "small"]);
    // The critic's check carries a picture.
    assert!(seen[1].body.to_string().contains("data:image/png;base64,"));

    let refused = || Canned::status(401, json!({"error": {"message": "Invalid token"}}));
    let server = Server::start(vec![refused(), refused(), refused()]);
    let url = server.base_url();
    let o = robotsmith(
        dir.path(),
        &[("ROBOTSMITH_MODEL_BASE_URL", &url), ("ROBOTSMITH_MODEL_API_KEY", "sk-x")],
        &["doctor"],
    );
    assert!(!o.status.success());
    let stdout = text(&o.stdout);
    assert_eq!(
        stdout.matches("FAILED: the server refused the API key (HTTP 401): Invalid token").count(),
        3,
        "{stdout}"
    );
    assert!(text(&o.stderr).contains("3 of 3 roles failed"));
    assert_eq!(server.requests()[0].authorization.as_deref(), Some("Bearer sk-x"));
}

#[test]
fn a_bad_config_is_refused_with_the_field_and_the_rule() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("robotsmith.toml");
    let cases = [
        (
            "[model]\nbase_url = \"http://127.0.0.1:9/v1\"\nmodel = \"m\"\ntemperature = 5\n",
            "model.temperature: must be within [0, 2], got 5",
        ),
        ("[model]\nbase_url = \"http://127.0.0.1:9/v1\"\nmodle = \"m\"\n", "unknown field `modle`"),
        ("[model]\nbase_url = \"http://127.0.0.1:9/v1\"\n", "model.model: must be set"),
        ("[model]\nbase_url = \"ftp://example.com/v1\"\nmodel = \"m\"\n", "model.base_url"),
    ];
    for (file, expected) in cases {
        std::fs::write(&config, file).unwrap();
        let o = robotsmith(dir.path(), &[], &["doctor"]);
        assert!(!o.status.success(), "{file}");
        let err = text(&o.stderr);
        assert!(err.contains(expected), "{file}: {err}");
    }
    std::fs::remove_file(&config).unwrap();
    let o = robotsmith(
        dir.path(),
        &[
            ("ROBOTSMITH_MODEL_BASE_URL", "http://127.0.0.1:9/v1"),
            ("ROBOTSMITH_MODEL", "m"),
            ("ROBOTSMITH_MODEL_BUDGET_USD", "lots"),
        ],
        &["doctor"],
    );
    assert!(
        text(&o.stderr).contains("ROBOTSMITH_MODEL_BUDGET_USD: must be a number >= 0, got 'lots'"),
        "{}",
        text(&o.stderr)
    );
}
