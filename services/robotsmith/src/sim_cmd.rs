//! `robotsmith sim run` and `sim task`: run a list of actions on a scene, or a method's
//! starting candidate on a task, and report what happened.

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
    let meshes = move |name: &str| -> Option<sim::SceneMesh> {
        let path = base.join(name);
        if path.extension().is_some_and(|e| e == "json") {
            let design = crate::tool_cmd::read_design(&path).ok()?;
            return tool::build(&design, &tool::NoMeshSource, &tool::BuildOptions::default())
                .ok()
                .map(|b| b.mesh.into());
        }
        geometry::io::load(&path).ok().map(Into::into)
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

#[derive(Debug, Clone, clap::Args)]
pub struct TaskArgs {
    /// A built-in task or a task file.
    task: String,
    /// Whose start to roll out: ours (the offline designer's tool and plan) or no_tool.
    #[arg(long, default_value = "ours")]
    method: String,
    /// Roll out on an MPM grid this many times coarser than the task's.
    #[arg(long, default_value_t = 1.0)]
    coarse: f64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also write the scene's renders at the start and the end, rollout.gif and
    /// rollout_sheet.png to this folder.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print every object's position, tilt and heading, and each particle set's centroid
    /// and box, every this many simulated seconds (the GIF's frames then come at the same
    /// pace).
    #[arg(long, value_name = "SECONDS")]
    trace: Option<f64>,
    /// The contact sheet close up on this object (such as tool).
    #[arg(long, value_name = "OBJECT")]
    focus: Option<String>,
    /// The contact sheet's frames from this simulated time on, s.
    #[arg(long, value_name = "SECONDS")]
    from: Option<f64>,
    /// The contact sheet's frames up to this simulated time, s.
    #[arg(long, value_name = "SECONDS")]
    to: Option<f64>,
}

/// `robotsmith sim task`: one rollout of a method's starting candidate, with its score and
/// what it cost (wall time, simulated time, particles), to see where a task stands before
/// optimising it.
pub fn task(args: &TaskArgs) -> anyhow::Result<()> {
    use pipeline::{Method, Simulator};
    tasks::check_coarse(args.coarse).map_err(|rule| anyhow::anyhow!("--coarse {rule}"))?;
    if let Some(t) = args.trace
        && !(t.is_finite() && t >= 0.01)
    {
        anyhow::bail!("--trace must be at least 0.01 s, got {t}");
    }
    let task = crate::run_cmd::load_task(&args.task)?.coarsened(args.coarse);
    let method = Method::parse(&args.method).map_err(anyhow::Error::msg)?;
    let start = pipeline::start(&task, method, &tool::BuildOptions::default())
        .map_err(anyhow::Error::msg)?;
    println!("{}: {}", method.name(), start.note);
    let started = std::time::Instant::now();
    let sim = Simulator {
        frame_every: args.trace.or(args.out.as_ref().map(|_| render_service::film::FRAME_SECONDS)),
        meshes: start.meshes.clone(),
        ..Simulator::default()
    };
    let rollout = sim.rollout(&task, &start.candidate, args.seed).map_err(anyhow::Error::msg)?;
    let wall = started.elapsed().as_secs_f64();
    if args.trace.is_some() {
        print_trace(&rollout.frames);
    }
    for (s, a) in rollout.evaluation.statuses.iter().zip(&start.candidate.plan) {
        let what = serde_json::to_string(a)?;
        let verdict = if s.ok { "ok    " } else { "FAILED" };
        println!("{:>7.2} s  {verdict}  {what} {}", s.time, s.reason);
    }
    let score = &rollout.evaluation.score;
    println!("score {:.3} ({})", score.p, if score.success { "success" } else { "not a success" });
    for (k, v) in &score.parts {
        println!("  {k:<24} {v:.4}");
    }
    if !score.reason.is_empty() {
        println!("  {}", score.reason);
    }
    let particles = rollout.world.mpm.as_ref().map_or(0, |m| m.sets.iter().map(|s| s.len()).sum());
    let mpm_time = rollout.world.mpm.as_ref().map_or(0.0, |m| m.time);
    println!(
        "{wall:.1} s wall for {:.2} s simulated; {particles} particles, stepped for {mpm_time:.2} s",
        rollout.world.time
    );
    if let Some(out) = &args.out {
        let focus =
            crate::run_cmd::SheetFocus { object: args.focus.clone(), from: args.from, to: args.to };
        crate::run_cmd::write_rollout_views(&task, &rollout, out, &focus)?;
    }
    Ok(())
}

/// Each frame's objects and the arm's TCP: position, tilt (the angle of the object's Z from the world's) and
/// heading (the angle of its X about the world's Z), in metres and degrees.
fn print_trace(frames: &[sim::Frame]) {
    let panda = robot::RobotDescription::panda();
    println!(
        "{:>7}  {:<12} {:>7} {:>7} {:>7} {:>6} {:>7}",
        "t (s)", "object", "x", "y", "z", "tilt", "heading"
    );
    for f in frames {
        let tcp = (f.q.len() >= 7).then(|| {
            let t = panda.fk(&f.q[..7]);
            let r = glam::DQuat::from_mat3(&t.matrix3);
            (
                "tcp".to_string(),
                sim::PoseRecord { pos: t.translation.to_array(), quat: r.to_array() },
            )
        });
        for (name, p) in f.poses.iter().map(|(n, p)| (n.clone(), *p)).chain(tcp) {
            let [x, y, z, w] = p.quat;
            let r = glam::DQuat::from_xyzw(x, y, z, w).normalize();
            let tilt = (r * glam::DVec3::Z).dot(glam::DVec3::Z).clamp(-1.0, 1.0).acos();
            let ax = r * glam::DVec3::X;
            let heading = ax.y.atan2(ax.x);
            println!(
                "{:>7.2}  {name:<12} {:>7.3} {:>7.3} {:>7.3} {:>6.1} {:>7.1}",
                f.time,
                p.pos[0],
                p.pos[1],
                p.pos[2],
                tilt.to_degrees(),
                heading.to_degrees()
            );
        }
        for (k, set) in f.particles.iter().enumerate() {
            print_particles(f.time, k, set);
        }
    }
}

/// One particle set's count, centroid and bounding box, so a trace shows where material
/// goes (out of a container, onto the floor) without a render.
fn print_particles(time: f64, set: usize, particles: &[[f32; 3]]) {
    if particles.is_empty() {
        return;
    }
    let (mut lo, mut hi, mut sum) = ([f32::MAX; 3], [f32::MIN; 3], [0.0f64; 3]);
    for p in particles {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
            sum[a] += p[a] as f64;
        }
    }
    let n = particles.len() as f64;
    println!(
        "{time:>7.2}  {:<12} {:>7.3} {:>7.3} {:>7.3}  box ({:.3}, {:.3}, {:.3})..({:.3}, {:.3}, {:.3}), {} particles",
        format!("particles {set}"),
        sum[0] / n,
        sum[1] / n,
        sum[2] / n,
        lo[0],
        lo[1],
        lo[2],
        hi[0],
        hi[1],
        hi[2],
        particles.len()
    );
}
