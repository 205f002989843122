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
