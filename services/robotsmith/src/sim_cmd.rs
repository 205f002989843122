//! `robotsmith sim run`: run a list of actions on a scene and report what happened.

use std::path::{Path, PathBuf};

use anyhow::Context;

#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The scene (ground, objects, robot) as JSON.
    scene: PathBuf,
    /// The actions: a JSON list of {"move"|"grasp"|"release": ...}.
    actions: PathBuf,
    /// Write rollout.json (statuses, trajectory, final poses, contacts) here.
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn read(path: &Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("failed to read {}", path.display()))
}

pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    let scene = sim::SceneSpec::from_json(&read(&args.scene)?)
        .map_err(|e| anyhow::anyhow!("{} is not a valid scene: {e}", args.scene.display()))?;
    let actions: Vec<sim::Action> = serde_json::from_str(&read(&args.actions)?).map_err(|e| {
        anyhow::anyhow!("{} is not a valid action list: {e}", args.actions.display())
    })?;
    // Mesh objects name files beside the scene: a mesh (.obj, .stl, .glb) or a tool design
    // (.json), which is built as `tool build` would.
    let base = args.scene.parent().unwrap_or(Path::new(".")).to_path_buf();
    let meshes = move |name: &str| -> Option<geometry::Mesh> {
        let path = base.join(name);
        if path.extension().is_some_and(|e| e == "json") {
            let design = crate::tool_cmd::read_design(&path).ok()?;
            return tool::build(&design, &tool::NoMeshSource, &tool::BuildOptions::default())
                .ok()
                .map(|b| b.mesh);
        }
        geometry::io::load(&path).ok()
    };
    let result = sim::rollout_with_meshes(&scene, &actions, args.seed, &meshes)?;
    for (s, a) in result.statuses.iter().zip(&actions) {
        let what = serde_json::to_string(a)?;
        if s.ok {
            println!("{:>7.2} s  ok      {what}", s.time);
        } else {
            println!("{:>7.2} s  FAILED  {what}: {}", s.time, s.reason);
        }
    }
    for (name, p) in &result.final_poses {
        println!("{name:<12} at ({:.3}, {:.3}, {:.3})", p.pos[0], p.pos[1], p.pos[2]);
    }
    if let Some(f) = &result.failure {
        println!("rollout failed: {f}");
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("failed to create {}", dir.display()))?;
        let path = dir.join("rollout.json");
        let tmp = dir.join(".rollout.json.partial");
        std::fs::write(&tmp, serde_json::to_vec(&result)?)
            .with_context(|| format!("failed to write {}", path.display()))?;
        std::fs::rename(&tmp, &path)
            .with_context(|| format!("failed to write {}", path.display()))?;
        println!("wrote {} ({} steps)", path.display(), result.trajectory.len());
    }
    Ok(())
}
