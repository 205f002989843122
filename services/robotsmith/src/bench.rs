//! `robotsmith bench ...`: benchmarks that print their figures. The comparison with the
//! paper's Python stack runs from `bench/geometry.sh`, which calls `bench geometry --export`.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use geometry::{Grid, Mesh};
use tool::{BuildOptions, NoMeshSource, Solid, ToolDesign};

/// The funnel example, built in when no design is given.
const FUNNEL: &str = include_str!("../../../assets/tools/funnel.json");

#[derive(Debug, Clone, clap::Args)]
pub struct GeometryArgs {
    /// Design to build (default: the funnel example).
    #[arg(long)]
    design: Option<PathBuf>,
    /// Runs to time; the median run is reported.
    #[arg(long, default_value_t = 5)]
    repeat: usize,
    /// Also write the build as a plan of add/sub steps on one grid, for the Python peer.
    #[arg(long)]
    export: Option<PathBuf>,
    /// Print the result as one JSON object on the last line.
    #[arg(long)]
    json: bool,
}

pub fn geometry(args: &GeometryArgs) -> anyhow::Result<()> {
    let design = match &args.design {
        Some(path) => crate::tool_cmd::read_design(path)?,
        None => {
            ToolDesign::from_json(FUNNEL).map_err(|e| anyhow::anyhow!("built-in funnel: {e}"))?
        }
    };
    if args.repeat == 0 || args.repeat > 1000 {
        bail!("--repeat must be within 1..=1000, got {}", args.repeat);
    }
    let options = BuildOptions::default();
    let mut runs = Vec::with_capacity(args.repeat);
    for _ in 0..args.repeat {
        runs.push(tool::build(&design, &NoMeshSource, &options)?);
    }
    runs.sort_by(|a, b| a.report.timings.total_s().total_cmp(&b.report.timings.total_s()));
    let median = &runs[runs.len() / 2];
    let t = &median.report.timings;
    println!(
        "geometry: '{}' at {}^3, simplified to {} faces, median of {} runs",
        design.name, options.resolution, options.target_faces, args.repeat
    );
    for (stage, secs) in [
        ("primitives", t.primitives_s),
        ("voxelise", t.voxelise_s),
        ("extract", t.extract_s),
        ("simplify", t.simplify_s),
        ("checks", t.checks_s),
    ] {
        println!("  {stage:<11} {:>9.2} ms", secs * 1e3);
    }
    let build_s = t.total_s() - t.checks_s;
    println!("  {:<11} {:>9.2} ms (build without checks)", "total", build_s * 1e3);
    println!(
        "  result      {} faces, volume {:.4e} m^3, watertight {}",
        median.report.faces, median.report.mass.volume, median.report.topology.watertight
    );
    if let Some(dir) = &args.export {
        export_plan(&median.solid, &options, dir)?;
        println!("  plan        {}", dir.display());
    }
    if args.json {
        let json = serde_json::json!({
            "peer": "robotsmith",
            "stages": {
                "primitives_s": t.primitives_s,
                "voxelise_s": t.voxelise_s,
                "extract_s": t.extract_s,
                "simplify_s": t.simplify_s,
                "total_s": build_s,
            },
            "faces": median.report.faces,
            "volume": median.report.mass.volume,
        });
        println!("{json}");
    }
    Ok(())
}

/// Genesis 1.4.5 on this kind of machine's CPU, unbatched, dt 0.01, measured side by side
/// with this bench, both pinned to one core, on 2026-12-19 (ours then: 6,605 steps/s). The
/// older anchor in `shared/design/ANCHORS.md` (1,186, 2026-12-13) was not side by side.
const GENESIS_RIGID_STEPS_PER_S: f64 = 2681.0;
const GENESIS_RIGID_MEASURED: &str = "2026-12-19, side by side, one core";

#[derive(Debug, Clone, clap::Args)]
pub struct RigidArgs {
    /// Wall-clock seconds to step for (after a warm-up).
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
    /// Control step, seconds (the anchor's is 0.01).
    #[arg(long, default_value_t = 0.01)]
    dt: f64,
    /// Print the result as one JSON object on the last line.
    #[arg(long)]
    json: bool,
}

pub fn rigid(args: &RigidArgs) -> anyhow::Result<()> {
    use sim::sweep::{sweep_scene, sweep_target};
    if !(args.seconds > 0.0 && args.seconds <= 600.0) {
        bail!("--seconds must be within (0, 600], got {}", args.seconds);
    }
    let mut world =
        sim::World::new(&sweep_scene(4, args.dt)).map_err(|e| anyhow::anyhow!("--dt: {e}"))?;
    for k in 0..10 {
        world.set_arm_targets(&sweep_target(k, args.dt));
        world.step();
    }
    let started = std::time::Instant::now();
    let mut steps = 0usize;
    while started.elapsed().as_secs_f64() < args.seconds {
        for _ in 0..100 {
            world.set_arm_targets(&sweep_target(10 + steps, args.dt));
            world.step();
            steps += 1;
        }
    }
    let wall = started.elapsed().as_secs_f64();
    if let Some(body) = world.blown_up() {
        bail!("the simulation blew up ({body} left the scene)");
    }
    let steps_per_s = steps as f64 / wall;
    let realtime = steps_per_s * args.dt;
    println!("rigid: Panda + 4 free boxes, arm sweeping, dt {} s, 1 thread", args.dt);
    println!(
        "  robotsmith  {steps_per_s:>9.0} steps/s = {realtime:>7.1} simulated s per wall s ({steps} steps)"
    );
    if (args.dt - 0.01).abs() < 1e-12 {
        let genesis = GENESIS_RIGID_STEPS_PER_S;
        println!(
            "  genesis     {genesis:>9.0} steps/s = {:>7.1} simulated s per wall s (last measured {GENESIS_RIGID_MEASURED})",
            genesis * 0.01
        );
        println!("  ratio       {:.1}x Genesis CPU (goal: 5x)", steps_per_s / genesis);
    }
    let (push_sim, push_wall, push_steps) = push_rollout()?;
    println!(
        "push: grasp a 20 cm bar, push a free box with it ({push_sim:.1} s simulated, {push_steps} steps)"
    );
    println!(
        "  robotsmith  {:>9.0} steps/s = {:>7.1} simulated s per wall s (grasp trials in forks count as wall time only)",
        push_steps as f64 / push_wall,
        push_sim / push_wall
    );
    if args.json {
        let json = serde_json::json!({ "peer": "robotsmith", "steps_per_s": steps_per_s, "realtime_factor": realtime,
            "dt": args.dt, "push_realtime_factor": push_sim / push_wall });
        println!("{json}");
    }
    Ok(())
}

/// Part (b): the arm grasps a bar and pushes a box across the floor with it.
fn push_rollout() -> anyhow::Result<(f64, f64, usize)> {
    let (scene, actions) = sim::sweep::push_scene_and_actions();
    let started = std::time::Instant::now();
    let r = sim::rollout(&scene, &actions, 0)?;
    let wall = started.elapsed().as_secs_f64();
    if let Some(failed) = r.statuses.iter().find(|s| !s.ok) {
        bail!("the push rollout failed at action {}: {}", failed.index, failed.reason);
    }
    let simulated = r.statuses.last().map_or(0.0, |s| s.time);
    Ok((simulated, wall, r.trajectory.len()))
}

/// The solid as an ordered list of add/sub steps on one grid, when it has that form.
fn steps(solid: &Solid, out: &mut Vec<(&'static str, Mesh)>, first: bool) -> anyhow::Result<()> {
    match solid {
        Solid::Leaf { mesh, .. } => out.push(("add", mesh.clone())),
        Solid::Union(children) => {
            for (i, c) in children.iter().enumerate() {
                if i > 0 && has_subtraction(c) {
                    bail!("this design is not a plain sequence of add/sub steps");
                }
                steps(c, out, first && i == 0)?;
            }
        }
        Solid::Subtract(base, minus) => {
            if !first {
                bail!("this design is not a plain sequence of add/sub steps");
            }
            steps(base, out, first)?;
            let mut removed = Vec::new();
            steps(minus, &mut removed, false)?;
            out.extend(removed.into_iter().map(|(_, m)| ("sub", m)));
        }
    }
    Ok(())
}

fn has_subtraction(solid: &Solid) -> bool {
    match solid {
        Solid::Leaf { .. } => false,
        Solid::Union(c) => c.iter().any(has_subtraction),
        Solid::Subtract(..) => true,
    }
}

fn export_plan(solid: &Solid, options: &BuildOptions, dir: &Path) -> anyhow::Result<()> {
    let mut list = Vec::new();
    steps(solid, &mut list, true)?;
    let grid = Grid::empty(solid.aabb(), options.resolution);
    std::fs::create_dir_all(dir).with_context(|| format!("failed to create {}", dir.display()))?;
    let mut plan_steps = Vec::new();
    for (i, (op, mesh)) in list.iter().enumerate() {
        let name = format!("step{i}.obj");
        std::fs::write(dir.join(&name), geometry::io::to_obj(mesh))?;
        plan_steps.push(serde_json::json!({ "op": op, "mesh": name }));
    }
    let plan = serde_json::json!({
        "design": "funnel",
        "resolution": options.resolution,
        "origin": grid.origin.to_array(),
        "spacing": grid.spacing,
        "target_faces": options.target_faces,
        "steps": plan_steps,
    });
    std::fs::write(dir.join("plan.json"), serde_json::to_vec_pretty(&plan)?)?;
    Ok(())
}

/// Genesis 1.4.5 CPU, one thread, plate pressing a 0.1 m cube: million particle-substeps per
/// second for (particles, dough, liquid, when dough was measured). The 20k and 80k dough
/// figures were measured side by side with this bench by `bench/mpm_genesis.sh`, both
/// pinned to one core, on 2026-12-22 (Genesis 0.80 and 0.77; on 2026-12-19 the same script
/// gave it 1.09 and 1.17 on another machine of this kind); the others are the older records
/// of `shared/design/ANCHORS.md`, not side by side, and read high ratios.
const OLD_GENESIS_MPM: &str = "2026-12-13, not side by side";
const GENESIS_MPM: [(usize, f64, Option<f64>, &str); 3] = [
    (5_000, 0.40, Some(0.48), OLD_GENESIS_MPM),
    (20_000, 0.80, Some(0.56), "2026-12-22, side by side"),
    (80_000, 0.77, None, "2026-12-22, side by side"),
];

#[derive(Debug, Clone, clap::Args)]
pub struct MpmArgs {
    /// Wall-clock seconds per scene (after a warm-up).
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
}

pub fn mpm(args: &MpmArgs) -> anyhow::Result<()> {
    if !(args.seconds > 0.0 && args.seconds <= 600.0) {
        bail!("--seconds must be within (0, 600], got {}", args.seconds);
    }
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
        pool.install(|| mpm_scenes(args, threads))?;
    }
    Ok(())
}

fn mpm_scenes(args: &MpmArgs, threads: usize) -> anyhow::Result<()> {
    use mpm::glam_types::{Quat, Vec3};
    println!(
        "mpm: a plate pressing a 0.1 m cube at 0.1 m/s, {threads} thread(s); ratio to Genesis CPU on 1 thread as last measured (bench/mpm_genesis.sh measures it side by side)"
    );
    println!(
        "  {:<8} {:>9} {:>14} {:>10} {:>14} {:>8}  genesis measured",
        "material", "particles", "M p-substep/s", "B/particle", "genesis M/s", "ratio"
    );
    for &(target, genesis_dough, genesis_liquid, measured) in &GENESIS_MPM {
        for (name, material, genesis, measured) in [
            ("dough", mpm::Material::dough(), Some(genesis_dough), measured),
            ("liquid", mpm::Material::water(), genesis_liquid, OLD_GENESIS_MPM),
        ] {
            let Some(genesis) = genesis else { continue };
            // Two particles per cell along each axis; the cell size sets the count.
            let per_axis = (target as f64).cbrt();
            let dx = (2.0 * 0.1 / per_axis) as f32;
            let domain = mpm::Domain {
                lo: Vec3::new(-0.12, -0.12, -0.03),
                hi: Vec3::new(0.12, 0.12, 0.16),
                dx,
            };
            let mut world = mpm::MpmWorld::new(domain);
            world.sets.push(mpm::ParticleSet::block(
                material,
                Vec3::new(-0.05, -0.05, 0.0),
                Vec3::new(0.05, 0.05, 0.1),
                dx,
                2,
            ));
            world.colliders.push(mpm::Collider::ground());
            let mut plate = mpm::Collider {
                sdf: mpm::Sdf::cuboid(
                    Vec3::new(0.0, 0.0, 0.111),
                    Vec3::new(0.1, 0.1, 0.01),
                    Quat::IDENTITY,
                ),
                velocity: Vec3::new(0.0, 0.0, -0.1),
                angular_velocity: Vec3::ZERO,
                friction: 0.5,
            };
            let n = world.sets[0].len();
            let (mut substeps, mut wall) = (0usize, 0.0f64);
            let mut warm = true;
            while wall < args.seconds {
                world.colliders.truncate(1);
                world.colliders.push(plate.clone());
                let started = std::time::Instant::now();
                let taken = world.advance(2e-3).map_err(|e| anyhow::anyhow!("{name} {n}: {e}"))?;
                if warm {
                    warm = false;
                } else {
                    wall += started.elapsed().as_secs_f64();
                    substeps += taken;
                }
                plate.advance(2e-3);
            }
            let rate = (substeps * n) as f64 / wall / 1e6;
            println!(
                "  {name:<8} {n:>9} {rate:>14.2} {:>10.0} {genesis:>14.2} {:>7.1}x  {measured}",
                world.bytes_per_particle(),
                rate / genesis
            );
        }
    }
    Ok(())
}
