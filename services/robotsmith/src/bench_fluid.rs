//! `robotsmith bench fluid`: the particle fluid (water, `mpm::sph`) on its two benchmark
//! scenes, a dam break in a box and a pour from a tipped cup through a funnel with a 1 cm
//! bore into a bottle, at fill_bottle's 4 mm and transport_water's 8 mm, on one thread.

use anyhow::bail;
use mpm::glam_types::{Quat, Vec3};

#[derive(Debug, Clone, clap::Args)]
pub struct FluidArgs {
    /// Simulated seconds per scene (after the first 2 ms step, not timed).
    #[arg(long, default_value_t = 1.0)]
    seconds: f64,
}

/// Genesis's SPH (WCSPH, the reference's water settings, 4 mm, 10,648 particles: this dam
/// break) on one core, as last measured beside this bench by `bench/sph_genesis.sh` on this
/// kind of machine (rerun it for the figure of the day).
const GENESIS_SPH: (f64, f64, &str) =
    (0.23, 0.0044, "2026-12-20, bench/sph_genesis.sh, WCSPH, 4 mm dam break, 10,648 particles");

fn revolved(profile: &[(f64, f64)], spacing: f32) -> anyhow::Result<mpm::Shape> {
    let mesh = geometry::primitives::revolve(profile, 48);
    let vertices: Vec<Vec3> = mesh.vertices.iter().map(|v| v.as_vec3()).collect();
    Ok(mpm::Shape::Mesh(mpm::MeshSdf::cached(&vertices, &mesh.triangles, spacing)?))
}

/// A block of `n`^3 particles `d` apart with its low corner at `lo`.
fn block(lo: Vec3, n: usize, d: f32) -> mpm::ParticleSet {
    let mut x = Vec::with_capacity(n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                x.push(lo + (Vec3::new(i as f32, j as f32, k as f32) + 0.5) * d);
            }
        }
    }
    mpm::ParticleSet::sph(x, d)
}

/// The dam break: an 8.8 cm cube of water in the corner of a 20 cm box.
fn dam_break(d: f32) -> mpm::MpmWorld {
    let mut w = mpm::MpmWorld::new(mpm::Domain {
        lo: Vec3::new(-0.05, -0.05, -0.02),
        hi: Vec3::new(0.25, 0.25, 0.3),
        dx: d,
    });
    w.colliders.push(mpm::Collider::ground());
    let wall = |centre: Vec3, half: Vec3| {
        mpm::Collider::fixed(mpm::Sdf::cuboid(centre, half, Quat::IDENTITY), 0.0)
    };
    w.colliders.push(wall(Vec3::new(-0.01, 0.1, 0.1), Vec3::new(0.01, 0.12, 0.1)));
    w.colliders.push(wall(Vec3::new(0.21, 0.1, 0.1), Vec3::new(0.01, 0.12, 0.1)));
    w.colliders.push(wall(Vec3::new(0.1, -0.01, 0.1), Vec3::new(0.12, 0.01, 0.1)));
    w.colliders.push(wall(Vec3::new(0.1, 0.21, 0.1), Vec3::new(0.12, 0.01, 0.1)));
    w.sets.push(block(Vec3::ZERO, (0.088 / d).round() as usize, d));
    w
}

/// The pour: a cup of water held over a funnel in a bottle's neck, tipped 135 degrees
/// about its rim over 5 s; returns the world and the cup's collider index, pose and pivot.
fn pour(d: f32) -> anyhow::Result<(mpm::MpmWorld, Vec3, Vec3)> {
    let mut w = mpm::MpmWorld::new(mpm::Domain {
        lo: Vec3::new(-0.15, -0.1, -0.02),
        hi: Vec3::new(0.15, 0.1, 0.45),
        dx: d,
    });
    w.colliders.push(mpm::Collider::ground());
    let fixed = |shape, at| mpm::Collider::fixed(mpm::Sdf::at(shape, at, Quat::IDENTITY), 0.0);
    let (r, h, n, top, t) = (0.045, 0.13, 0.016, 0.17, 0.006);
    let bottle = [
        (0.0, 0.0),
        (r, 0.0),
        (r, h),
        (n + t, h),
        (n + t, top),
        (n, top),
        (n, h - t),
        (r - t, h - t),
        (r - t, t),
        (0.0, t),
    ];
    w.colliders.push(fixed(revolved(&bottle, 0.002)?, Vec3::ZERO));
    let funnel =
        [(0.005, 0.0), (0.011, 0.0), (0.011, 0.03), (0.056, 0.09), (0.05, 0.09), (0.005, 0.036)];
    let funnel_at = Vec3::new(0.0, 0.0, top as f32 - 0.02);
    w.colliders.push(fixed(revolved(&funnel, 0.002)?, funnel_at));
    let (cr, ch, ct) = (0.032f32, 0.12f32, 0.006f32);
    let cup =
        [(0.0, 0.0), (0.032, 0.0), (0.032, 0.12), (0.026, 0.12), (0.026, 0.006), (0.0, 0.006)];
    let cup_at = Vec3::new(-0.05, 0.0, funnel_at.z + 0.1 - ch);
    w.colliders.push(fixed(revolved(&cup, 0.002)?, cup_at));
    let radius = cr - ct - d / 2.0;
    let steps = (radius / d).ceil() as i32;
    let mut x = Vec::new();
    for k in 0..((0.07 - ct - d / 2.0) / d).floor() as i32 {
        for j in -steps..steps {
            for i in -steps..steps {
                let p = Vec3::new((i as f32 + 0.5) * d, (j as f32 + 0.5) * d, 0.0);
                if p.length() <= radius {
                    x.push(cup_at + p + Vec3::new(0.0, 0.0, ct + d / 2.0 + (k as f32 + 0.5) * d));
                }
            }
        }
    }
    w.sets.push(mpm::ParticleSet::sph(x, d));
    Ok((w, cup_at, cup_at + Vec3::new(cr, 0.0, ch)))
}

/// Set the pour's cup where the tip has it at `time` (135 degrees over 5 s, a smooth start
/// and stop), moving on at its rate.
fn place_cup(w: &mut mpm::MpmWorld, cup_at: Vec3, pivot: Vec3, time: f32, step: f32) {
    let angle = |s: f32| {
        let u = (s / 5.0).clamp(0.0, 1.0);
        135f32.to_radians() * (3.0 * u * u - 2.0 * u * u * u)
    };
    let (a, b) = (angle(time), angle(time + step));
    let rotation = Quat::from_axis_angle(-Vec3::Y, a);
    let omega = -Vec3::Y * ((b - a) / step);
    let position = pivot + rotation * (cup_at - pivot);
    let cup = &mut w.colliders[3];
    cup.sdf.position = position;
    cup.sdf.rotation = rotation;
    cup.angular_velocity = omega;
    cup.velocity = omega.cross(position - pivot);
}

pub fn fluid(args: &FluidArgs) -> anyhow::Result<()> {
    if !(args.seconds > 0.0 && args.seconds <= 60.0) {
        bail!("--seconds must be within (0, 60], got {}", args.seconds);
    }
    let (genesis_rate, genesis_speed, measured) = GENESIS_SPH;
    println!(
        "fluid: the particle fluid (PBF, {} iterations, {} ms substeps), 1 thread, {} simulated s per scene",
        mpm::sph::ITERATIONS,
        mpm::sph::SUBSTEP * 1e3,
        args.seconds
    );
    println!(
        "  Genesis SPH as last measured ({measured}): {genesis_rate} M particle-substeps/s, {genesis_speed} simulated s per wall s; ratio = ours / that, in simulated s per wall s"
    );
    println!(
        "  {:<10} {:>5} {:>9} {:>14} {:>12} {:>10} {:>8}",
        "scene", "size", "particles", "M p-substep/s", "sim s/wall s", "B/particle", "ratio"
    );
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    pool.install(|| -> anyhow::Result<()> {
        for d in [0.004f32, 0.008] {
            for scene in ["dam break", "pour"] {
                let (mut w, cup) = match scene {
                    "dam break" => (dam_break(d), None),
                    _ => {
                        let (w, at, pivot) = pour(d)?;
                        (w, Some((at, pivot)))
                    }
                };
                let n = w.sets[0].len();
                let step = 2e-3f32;
                let (mut time, mut wall, mut substeps) = (0.0f32, 0.0f64, 0usize);
                while f64::from(time) < args.seconds + f64::from(step) {
                    if let Some((at, pivot)) = cup {
                        place_cup(&mut w, at, pivot, time, step);
                    }
                    let started = std::time::Instant::now();
                    let taken = w
                        .advance(step.into())
                        .map_err(|e| anyhow::anyhow!("{scene} at {d} m: {e}"))?;
                    if time > 0.0 {
                        wall += started.elapsed().as_secs_f64();
                        substeps += taken;
                    }
                    time += step;
                }
                let simulated = f64::from(time - step);
                let speed = simulated / wall;
                let ratio = if d == 0.004 && scene == "dam break" {
                    format!("{:.1}x", speed / genesis_speed)
                } else {
                    "-".into()
                };
                println!(
                    "  {scene:<10} {:>3}mm {n:>9} {:>14.3} {speed:>12.4} {:>10.0} {ratio:>8}",
                    (d * 1e3).round(),
                    (substeps * n) as f64 / wall / 1e6,
                    w.bytes_per_particle(),
                );
            }
        }
        Ok(())
    })
}
