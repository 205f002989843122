//! Dough and water in the reference solver: dough rests without losing volume, a plate
//! flattens it, water stays in a container, and runs repeat bit for bit.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use glam::{Quat, Vec3};
use mpm::{Collider, Domain, Material, MpmWorld, ParticleSet, Sdf};

const DX: f32 = 0.01;

fn world_with(material: Material, lo: Vec3, hi: Vec3) -> MpmWorld {
    let mut w = MpmWorld::new(Domain {
        lo: Vec3::new(-0.15, -0.15, -0.05),
        hi: Vec3::new(0.15, 0.15, 0.2),
        dx: DX,
    });
    w.sets.push(ParticleSet::block(material, lo, hi, DX, 2));
    w.colliders.push(Collider::ground());
    w
}

fn dough_cube() -> MpmWorld {
    world_with(Material::dough(), Vec3::new(-0.03, -0.03, 0.0), Vec3::new(0.03, 0.03, 0.06))
}

fn top(w: &MpmWorld) -> f32 {
    w.sets[0].x.iter().map(|x| x.z).fold(f32::MIN, f32::max)
}

#[test]
fn a_dough_cube_rests_on_the_ground_and_keeps_its_volume() {
    let mut w = dough_cube();
    let (v0, m0) = (w.sets[0].current_volume(), w.total_mass());
    w.advance(1.0).unwrap();
    let v1 = w.sets[0].current_volume();
    assert!((v1 - v0).abs() / v0 < 0.02, "volume {v0} -> {v1}");
    assert_eq!(w.total_mass(), m0, "mass is conserved exactly");
    assert!(w.sets[0].x.iter().all(|x| x.z > -0.003), "no particle sinks into the ground");
    // Dough holds its shape under its own weight (2 kPa yield against ~350 Pa of weight).
    assert!(top(&w) > 0.05, "the cube slumped to {}", top(&w));
}

#[test]
fn a_plate_pressed_down_flattens_the_dough_and_spreads_it() {
    let mut w = dough_cube();
    let width0 = w.sets[0].x.iter().map(|x| x.x).fold(f32::MIN, f32::max);
    let m0 = w.total_mass();
    let mut plate = Collider {
        sdf: Sdf::cuboid(Vec3::new(0.0, 0.0, 0.08), Vec3::new(0.1, 0.1, 0.01), Quat::IDENTITY),
        velocity: Vec3::new(0.0, 0.0, -0.1),
        angular_velocity: Vec3::ZERO,
        friction: 0.5,
    };
    // Lower the plate at 0.1 m/s until its underside is at 0.02 m, one millisecond at a time.
    while plate.sdf.position.z - 0.01 > 0.02 {
        w.colliders.truncate(1);
        w.colliders.push(plate.clone());
        w.advance(1e-3).unwrap();
        plate.advance(1e-3);
    }
    assert!(top(&w) < 0.03, "dough still reaches {}", top(&w));
    let width = w.sets[0].x.iter().map(|x| x.x).fold(f32::MIN, f32::max);
    assert!(width > width0 + 0.01, "spread from {width0} to {width}");
    assert_eq!(w.total_mass(), m0);
}

#[test]
fn water_stays_in_a_container() {
    let mut w =
        world_with(Material::water(), Vec3::new(-0.03, -0.03, 0.005), Vec3::new(0.03, 0.03, 0.05));
    // Four walls around the water, 1 cm thick, 8 cm tall.
    for (c, h) in [
        (Vec3::new(0.045, 0.0, 0.04), Vec3::new(0.01, 0.06, 0.04)),
        (Vec3::new(-0.045, 0.0, 0.04), Vec3::new(0.01, 0.06, 0.04)),
        (Vec3::new(0.0, 0.045, 0.04), Vec3::new(0.06, 0.01, 0.04)),
        (Vec3::new(0.0, -0.045, 0.04), Vec3::new(0.06, 0.01, 0.04)),
    ] {
        w.colliders.push(Collider::fixed(Sdf::cuboid(c, h, Quat::IDENTITY), 0.0));
    }
    w.advance(1.0).unwrap();
    let inside =
        w.sets[0].x.iter().filter(|x| x.x.abs() < 0.036 && x.y.abs() < 0.036 && x.z < 0.08).count();
    let n = w.sets[0].len();
    assert!(inside as f64 >= 0.995 * n as f64, "{} of {n} escaped", n - inside);
    let v = w.sets[0].current_volume();
    assert!((v - 0.06 * 0.06 * 0.045).abs() / (0.06 * 0.06 * 0.045) < 0.03, "water volume {v}");
}

#[test]
fn the_same_run_twice_is_bit_identical() {
    let run = || {
        let mut w = dough_cube();
        w.sets[0]
            .v
            .iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = Vec3::new(0.0, 0.0, -0.5 - 0.001 * (i % 7) as f32));
        w.advance(0.2).unwrap();
        w.sets[0].x.iter().flat_map(|x| x.to_array().map(f32::to_bits)).collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn one_and_two_threads_give_bit_identical_particles() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut w = world_with(
                Material::water(),
                Vec3::new(-0.04, -0.04, 0.0),
                Vec3::new(0.04, 0.04, 0.12),
            );
            w.sets.push(ParticleSet::block(
                Material::dough(),
                Vec3::new(-0.02, -0.02, 0.13),
                Vec3::new(0.02, 0.02, 0.17),
                DX,
                2,
            ));
            w.advance(0.1).unwrap();
            w.sets
                .iter()
                .flat_map(|s| s.x.iter().flat_map(|x| x.to_array().map(f32::to_bits)))
                .collect::<Vec<_>>()
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn a_thin_blade_pushed_through_a_dough_bar_leaves_two_pieces() {
    let dx = 0.005;
    let mut w = MpmWorld::new(Domain {
        lo: Vec3::new(-0.1, -0.05, -0.03),
        hi: Vec3::new(0.1, 0.05, 0.1),
        dx,
    });
    // Three particles per cell (1.7 mm apart), so that a 5 mm cut is several spacings wide.
    w.sets.push(ParticleSet::block(
        Material::dough(),
        Vec3::new(-0.05, -0.01, 0.0),
        Vec3::new(0.05, 0.01, 0.02),
        dx,
        3,
    ));
    w.colliders.push(Collider::ground());
    // A 5 mm blade across the bar with a sharp edge (a square turned 45 degrees under it),
    // coming down at 0.2 m/s until the edge is at the ground.
    let a = 0.0025 / std::f32::consts::SQRT_2;
    let turned = Quat::from_rotation_y(std::f32::consts::FRAC_PI_4);
    let mut body =
        Sdf::cuboid(Vec3::new(0.0, 0.0, 0.0525), Vec3::new(0.0025, 0.04, 0.02), Quat::IDENTITY);
    let mut edge = Sdf::cuboid(
        Vec3::new(0.0, 0.0, 0.0325),
        Vec3::new(a, 0.04 / std::f32::consts::SQRT_2, a) * std::f32::consts::SQRT_2,
        turned,
    );
    let velocity = Vec3::new(0.0, 0.0, -0.2);
    let m0 = w.total_mass();
    let mut depth = 0.0325 - 0.0025;
    while depth > -0.001 {
        w.colliders.truncate(1);
        for sdf in [edge.clone(), body.clone()] {
            w.colliders.push(Collider {
                sdf,
                velocity,
                angular_velocity: Vec3::ZERO,
                friction: 0.0,
            });
        }
        w.advance(1e-3).unwrap();
        body = body.translated(velocity * 1e-3);
        edge = edge.translated(velocity * 1e-3);
        depth += velocity.z * 1e-3;
    }
    let set = &w.sets[0];
    // Cells a little wider than the particle spacing: neighbours within a piece share or
    // touch cells, a cut more than two cells wide separates them.
    let pieces = mpm::metrics::pieces(&set.x, set.mass, 0.00175);
    assert_eq!(pieces.len(), 2, "{pieces:?}");
    let (a, b) = (pieces[0].mass, pieces[1].mass);
    assert!((a - b).abs() / (a + b) < 0.1, "uneven halves: {a} and {b}");
    assert!(pieces[0].centroid.x.signum() != pieces[1].centroid.x.signum());
    let (c1, c2) = mpm::metrics::kmeans2(&set.x);
    assert!((c1 - c2).length() > 0.04, "k-means centroids {c1} {c2}");
    assert_eq!(w.total_mass(), m0);
}

#[test]
fn five_seconds_of_pressing_and_holding_stay_bounded_and_settle() {
    let mut w = dough_cube();
    let m0 = w.total_mass();
    let (_, p0) = w.energy();
    let mut plate = Collider {
        sdf: Sdf::cuboid(Vec3::new(0.0, 0.0, 0.08), Vec3::new(0.1, 0.1, 0.01), Quat::IDENTITY),
        velocity: Vec3::new(0.0, 0.0, -0.1),
        angular_velocity: Vec3::ZERO,
        friction: 0.5,
    };
    // Down at 0.1 m/s until the underside is at 2 cm, then held there until 5 s.
    let (mut fastest, mut most_kinetic) = (0.0f32, 0.0f64);
    for _ in 0..5000 {
        if plate.sdf.position.z - 0.01 <= 0.02 {
            plate.velocity = Vec3::ZERO;
        }
        w.colliders.truncate(1);
        w.colliders.push(plate.clone());
        w.advance(1e-3).unwrap();
        plate.advance(1e-3);
        let (k, p) = w.energy();
        // Pressing only lowers the dough: it never holds more energy than at the start.
        assert!(k + p <= p0 * 1.001, "energy rose from {p0} J to {} J", k + p);
        most_kinetic = most_kinetic.max(k);
        fastest = fastest.max(w.sets[0].v.iter().map(|v| v.length()).fold(0.0, f32::max));
    }
    let (k, _) = w.energy();
    eprintln!("fastest {fastest} m/s, most kinetic {most_kinetic} J, at the end {k} J");
    assert!(fastest < 1.0, "a particle reached {fastest} m/s under a plate moving at 0.1 m/s");
    assert!(k < 0.01 * most_kinetic, "still moving after 4.5 s held: {k} J of {most_kinetic} J");
    assert!(top(&w) < 0.025);
    assert_eq!(w.total_mass(), m0);
}

#[test]
fn an_empty_domain_costs_nothing() {
    // The same dough in a 30 cm box and in a 3 m one: the same grid blocks do the work.
    let run = |half: f32| {
        let mut w = MpmWorld::new(Domain {
            lo: Vec3::new(-half, -half, -0.05),
            hi: Vec3::new(half, half, 2.0 * half),
            dx: DX,
        });
        w.sets.push(ParticleSet::block(
            Material::dough(),
            Vec3::new(-0.03, -0.03, 0.0),
            Vec3::new(0.03, 0.03, 0.06),
            DX,
            2,
        ));
        w.colliders.push(Collider::ground());
        w.advance(0.05).unwrap();
        (w.active_blocks(), top(&w), w.bytes_per_particle(), w.sets[0].len())
    };
    let ((small_active, small_total), small_top, small_bytes, n) = run(0.15);
    let ((big_active, big_total), big_top, big_bytes, _) = run(1.5);
    assert_eq!(small_active, big_active);
    assert!(big_total > 500 * small_total, "{big_total} vs {small_total} blocks");
    assert!((small_top - big_top).abs() < 1e-4, "{small_top} vs {big_top}");
    // Only the block tables (8 bytes a block) grow with the domain.
    assert!(big_bytes - small_bytes < 8.0 * (big_total - small_total) as f64 / n as f64 + 1.0);
}
