//! Workspace rules a reviewer would otherwise check by hand: the numeric cores stay free
//! of IO crates, only the render crate depends on wgpu, and every Rust file opens with a
//! `//!` line saying what it is for.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// The synchronous cores of ARCHITECTURE.md; those not written yet are skipped until they are.
const CORES: &[&str] = &["tool", "geometry", "robot", "mpm", "sim", "tasks", "cmaes"];
const IO_CRATES: &[&str] =
    &["tokio", "sqlx", "axum", "tonic", "reqwest", "wgpu", "hyper", "async-std"];

#[test]
fn numeric_cores_do_not_depend_on_io_crates() {
    let mut checked = 0;
    for core in CORES {
        let manifest = root().join("crates").join(core).join("Cargo.toml");
        let Ok(text) = std::fs::read_to_string(&manifest) else { continue };
        checked += 1;
        let table: toml_lite::Deps = toml_lite::dependencies(&text);
        for dep in &table {
            assert!(
                !IO_CRATES.contains(&dep.as_str()),
                "crates/{core} depends on {dep}, an IO crate"
            );
        }
    }
    assert!(checked >= 2, "the tool and geometry cores exist");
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
