//! Workspace rules a reviewer would otherwise check by hand, read from `cargo metadata`'s
//! resolved graph: no core crate reaches an IO crate through any path, no service crate
//! depends on another, only the render crate depends on wgpu, and every Rust file opens
//! with a `//!` line saying what it is for.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// The cores of ARCHITECTURE.md: synchronous, no network, no database, no async runtime.
const CORES: &[&str] = &[
    "tool",
    "geometry",
    "robot",
    "mpm",
    "sim",
    "tasks",
    "cmaes",
    "designers",
    "pipeline",
    "render",
];
/// What no core may reach through any path of normal dependencies (wgpu only from render).
const IO_CRATES: &[&str] =
    &["tokio", "sqlx", "axum", "tonic", "reqwest", "rustls", "hyper", "async-std", "wgpu"];
/// The service crates: siblings over store, rpc and pipeline, none depending on another.
const SERVICES: &[&str] =
    &["designer", "geometry-service", "render-service", "sim-worker", "orchestrator", "api"];

/// The machine's target triple, as rustc says it.
fn host() -> String {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let out = std::process::Command::new(rustc).arg("-vV").output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines().find_map(|l| l.strip_prefix("host: ")).unwrap().to_string()
}

/// `cargo metadata`'s resolved graph for this machine's target (a dependency only a wasm
/// build has is not one here): each package's name and its normal dependencies.
fn normal_graph() -> std::collections::BTreeMap<String, Vec<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--locked", "--filter-platform", &host()])
        .arg("--manifest-path")
        .arg(root().join("Cargo.toml"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let name_of: std::collections::BTreeMap<&str, &str> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["id"].as_str().unwrap(), p["name"].as_str().unwrap()))
        .collect();
    let mut graph = std::collections::BTreeMap::new();
    for node in meta["resolve"]["nodes"].as_array().unwrap() {
        let deps = node["deps"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["dep_kinds"].as_array().unwrap().iter().any(|k| k["kind"].is_null()))
            .map(|d| name_of[d["pkg"].as_str().unwrap()].to_string())
            .collect();
        graph.insert(name_of[node["id"].as_str().unwrap()].to_string(), deps);
    }
    graph
}

/// Every package `from` reaches, each with one path to it.
fn reachable(
    graph: &std::collections::BTreeMap<String, Vec<String>>,
    from: &str,
) -> std::collections::BTreeMap<String, Vec<String>> {
    let mut seen = std::collections::BTreeMap::new();
    let mut todo = vec![vec![from.to_string()]];
    while let Some(path) = todo.pop() {
        let here = path.last().unwrap().clone();
        for dep in graph.get(&here).into_iter().flatten() {
            if !seen.contains_key(dep) {
                let mut longer = path.clone();
                longer.push(dep.clone());
                seen.insert(dep.clone(), longer.clone());
                todo.push(longer);
            }
        }
    }
    seen
}

#[test]
fn no_core_reaches_an_io_crate_through_any_path() {
    let graph = normal_graph();
    for core in CORES {
        assert!(graph.contains_key(*core), "the core crate {core} is missing from the workspace");
        for (dep, path) in reachable(&graph, core) {
            let io = IO_CRATES.contains(&dep.as_str()) || dep.starts_with("wgpu-");
            let allowed = *core == "render" && dep.starts_with("wgpu");
            assert!(!io || allowed, "{core} reaches {dep}: {}", path.join(" -> "));
        }
    }
}

/// The model clients do IO from the environment and the network: only the driver that
/// runs the model designer uses them.
#[test]
fn only_the_cli_depends_on_the_model_agents() {
    let graph = normal_graph();
    assert!(graph.contains_key("agents"), "the agents crate is missing");
    for (package, deps) in &graph {
        if deps.iter().any(|d| d == "agents") {
            assert_eq!(package, "robotsmith", "{package} depends on agents");
        }
    }
}

#[test]
fn no_service_crate_depends_on_another() {
    let graph = normal_graph();
    for service in SERVICES {
        let deps = graph.get(*service);
        let deps = deps.unwrap_or_else(|| panic!("the service crate {service} is missing"));
        for dep in deps {
            assert!(!SERVICES.contains(&dep.as_str()), "{service} depends on the service {dep}");
        }
    }
}

#[test]
fn only_the_render_crate_depends_on_wgpu() {
    let mut manifests = Vec::new();
    for dir in ["crates", "services"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap().flatten() {
            let manifest = e.path().join("Cargo.toml");
            if manifest.is_file() {
                manifests.push((format!("{dir}/{}", e.file_name().to_string_lossy()), manifest));
            }
        }
    }
    assert!(manifests.iter().any(|(name, _)| name == "crates/render"));
    for (name, manifest) in manifests {
        let deps = toml_lite::dependencies(&std::fs::read_to_string(&manifest).unwrap());
        let gpu = deps.iter().any(|d| d == "wgpu" || d.starts_with("wgpu-"));
        assert_eq!(
            gpu,
            name == "crates/render",
            "{}: only crates/render may depend on wgpu",
            manifest.display()
        );
    }
}

#[test]
fn every_rust_file_says_what_it_is_for() {
    let mut files = Vec::new();
    for dir in ["crates", "services", "fuzz/fuzz_targets"] {
        collect(&root().join(dir), &mut files);
    }
    assert!(files.len() > 10);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
        assert!(first.starts_with("//!"), "{} does not open with a //! line", f.display());
    }
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() && p.file_name().is_some_and(|n| n != "target") {
            collect(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Just enough TOML reading for `[dependencies]`-style tables (names only).
mod toml_lite {
    pub type Deps = Vec<String>;

    pub fn dependencies(text: &str) -> Deps {
        let mut out = Vec::new();
        let mut in_deps = false;
        for line in text.lines() {
            let line = line.trim();
            if line.starts_with('[') {
                in_deps = line.trim_matches(['[', ']']).ends_with("dependencies");
                continue;
            }
            if in_deps && let Some((name, _)) = line.split_once('=') {
                let name = name.trim().trim_end_matches(".workspace").to_string();
                if !name.is_empty() && !name.starts_with('#') {
                    out.push(name);
                }
            }
        }
        out
    }
}

/// ARCHITECTURE.md is a map of what is, not a plan or a diary.
#[test]
fn the_architecture_map_speaks_of_what_is() {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    for (n, line) in text.lines().enumerate() {
        let lower = line.to_lowercase();
        let words: Vec<&str> = lower.split(|c: char| !c.is_alphanumeric()).collect();
        let issue = words.windows(2).any(|w| w[0] == "issue" && w[1].parse::<u32>().is_ok());
        let plan = lower.contains("comes next") || words.contains(&"later");
        assert!(!issue && !plan, "ARCHITECTURE.md:{}: '{line}' speaks of plans", n + 1);
    }
    assert!(text.contains("### Cores") && text.contains("## Invariants"));
}
