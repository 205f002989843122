//! `robotsmith bench render`: the five views of the funnel at 512 x 512 and a scene of 20k
//! particles, timed per view on whatever adapter opens (lavapipe without a GPU), against
//! the goal of five views of a 3000-face tool in under a second.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;

use glam::{DAffine3, DVec3, Vec3};
use render::{Colour, Particles, Renderer, Scene, View};
use tool::ToolDesign;

const FUNNEL: &str = include_str!("../../../assets/tools/funnel.json");
/// The goal for five 512 x 512 views of a 3000-face tool, seconds.
const GOAL_S: f64 = 1.0;

#[derive(Debug, Clone, clap::Args)]
pub struct RenderArgs {
    /// Passes over the five views to time after a warm-up pass; the median is reported.
    #[arg(long, default_value_t = 5)]
    repeat: usize,
    /// Pixels a side.
    #[arg(long, default_value_t = 512)]
    size: u32,
    /// Particles in the particle scene.
    #[arg(long, default_value_t = 20_000)]
    particles: usize,
    /// Print the result as one JSON object on the last line.
    #[arg(long)]
    json: bool,
    /// Also write the views timed, as funnel_VIEW.png and particles_VIEW.png, here.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
}

fn write_views(
    renderer: &Renderer,
    scene: &Scene,
    size: u32,
    dir: &Path,
    prefix: &str,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("failed to create {}", dir.display()))?;
    for view in View::ALL {
        let path = dir.join(format!("{prefix}_{}.png", view.name()));
        let png = renderer.render_view(scene, view, size, size)?.to_png()?;
        std::fs::write(&path, png)
            .with_context(|| format!("failed to write {}", path.display()))?;
    }
    Ok(())
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs.get(xs.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Seconds per view for each view of `scene`: the first (cold) pass, then the median of
/// `repeat` passes.
fn time_views(
    renderer: &Renderer,
    scene: &Scene,
    size: u32,
    repeat: usize,
) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let mut cold = Vec::new();
    let mut runs: Vec<Vec<f64>> = vec![Vec::new(); View::ALL.len()];
    for pass in 0..=repeat {
        for (k, view) in View::ALL.into_iter().enumerate() {
            let t = Instant::now();
            renderer.render_view(scene, view, size, size)?;
            let s = t.elapsed().as_secs_f64();
            if pass == 0 { cold.push(s) } else { runs[k].push(s) }
        }
    }
    Ok((cold, runs.into_iter().map(median).collect()))
}

/// A dough block of about `count` particles on a 4 mm lattice, with the funnel above it.
fn particle_scene(tool: &Scene, count: usize) -> Scene {
    let side = (count as f64).cbrt().round().max(1.0) as usize;
    let spacing = 0.004f32;
    let mut positions = Vec::with_capacity(count);
    'fill: for k in 0..side + 1 {
        for j in 0..side {
            for i in 0..side {
                if positions.len() == count {
                    break 'fill;
                }
                let p = Vec3::new(i as f32, j as f32, k as f32 + 0.5) * spacing;
                positions.push(p - Vec3::new(0.5, 0.5, 0.0) * spacing * side as f32);
            }
        }
    }
    let mut scene = tool.clone();
    let lift =
        DAffine3::from_translation(DVec3::new(0.0, 0.0, f64::from(spacing) * side as f64 + 0.02));
    for o in &mut scene.objects {
        o.pose = lift * o.pose;
    }
    scene.particles.push(Particles {
        name: "dough".into(),
        positions,
        radius: spacing * 0.6,
        colour: Colour::DOUGH,
    });
    scene
}

pub fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let design =
        ToolDesign::from_json(FUNNEL).map_err(|e| anyhow::anyhow!("built-in funnel: {e}"))?;
    let built = tool::build(&design, &tool::NoMeshSource, &tool::BuildOptions::default())?;
    let tool_scene = render::tools::tool_scene(&built);

    let t = Instant::now();
    let renderer = Renderer::new()?;
    let open_s = t.elapsed().as_secs_f64();
    println!(
        "adapter {} ({}x MSAA), opened with pipelines in {:.3} s",
        renderer.adapter(),
        renderer.samples(),
        open_s
    );

    let (cold, warm) = time_views(&renderer, &tool_scene, args.size, args.repeat)?;
    println!(
        "funnel ({} faces), {}x{}, median of {} passes after a cold one:",
        tool_scene.face_count(),
        args.size,
        args.size,
        args.repeat
    );
    for (k, view) in View::ALL.into_iter().enumerate() {
        println!(
            "  {:<9} {:>7.1} ms   (cold {:>7.1} ms)",
            view.name(),
            warm[k] * 1e3,
            cold[k] * 1e3
        );
    }
    let total: f64 = warm.iter().sum();
    let cold_total: f64 = cold.iter().sum();
    println!(
        "  five views {:.3} s ({:.2} x the {GOAL_S} s goal); cold {:.3} s; with opening the device {:.3} s",
        total,
        total / GOAL_S,
        cold_total,
        cold_total + open_s
    );

    let image = renderer.render_view(&tool_scene, View::Iso, args.size, args.size)?;
    let t = Instant::now();
    let png = image.to_png()?;
    let png_s = t.elapsed().as_secs_f64();
    println!("  png encoding {:.1} ms a view ({} bytes)", png_s * 1e3, png.len());

    let particles = particle_scene(&tool_scene, args.particles);
    let (pcold, pwarm) = time_views(&renderer, &particles, args.size, args.repeat)?;
    println!("{} particles and the funnel:", particles.particle_count());
    for (k, view) in View::ALL.into_iter().enumerate() {
        println!(
            "  {:<9} {:>7.1} ms   (cold {:>7.1} ms)",
            view.name(),
            pwarm[k] * 1e3,
            pcold[k] * 1e3
        );
    }
    let ptotal: f64 = pwarm.iter().sum();
    println!("  five views {ptotal:.3} s, {:.1} ms a view", ptotal / 5.0 * 1e3);

    if let Some(dir) = &args.out {
        write_views(&renderer, &tool_scene, args.size, dir, "funnel")?;
        write_views(&renderer, &particles, args.size, dir, "particles")?;
        println!("wrote the views to {}", dir.display());
    }
    if args.json {
        let per_view: serde_json::Map<String, serde_json::Value> = View::ALL
            .into_iter()
            .zip(&warm)
            .map(|(v, s)| (v.name().to_string(), serde_json::json!(s)))
            .collect();
        let json = serde_json::json!({
            "adapter": renderer.adapter(),
            "samples": renderer.samples(),
            "size": args.size,
            "open_s": open_s,
            "faces": tool_scene.face_count(),
            "view_s": per_view,
            "five_views_s": total,
            "five_views_cold_s": cold_total,
            "png_s": png_s,
            "particles": particles.particle_count(),
            "particle_view_s": ptotal / 5.0,
        });
        println!("{json}");
    }
    Ok(())
}
