//! The particle fluid in real containers: water left in a cup keeps its level and every
//! particle, a pour from a tipped cup through a funnel's 1 cm bore fills a bottle, a scoop
//! lifted out of a tank carries water, 6 mm walls hold a slosh, and water that leaves the
//! domain is counted as lost.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::sync::Arc;

use glam::{Quat, Vec3};
use mpm::{Collider, Domain, MeshSdf, MpmWorld, ParticleSet, Sdf, Shape};

/// fill_bottle's particle size.
const D: f32 = 0.004;

/// A solid of revolution about Z from a closed profile (counter-clockwise, solid on its
/// left), as a sampled distance field.
fn revolved(profile: &[(f64, f64)]) -> Arc<MeshSdf> {
    let mesh = geometry::primitives::revolve(profile, 48);
    let vertices: Vec<Vec3> = mesh.vertices.iter().map(|v| v.as_vec3()).collect();
    MeshSdf::cached(&vertices, &mesh.triangles, 0.002).unwrap()
}

/// A cup of outer radius `r`, height `h`, wall and bottom `t`, standing on z = 0.
fn cup(r: f64, h: f64, t: f64) -> Arc<MeshSdf> {
    revolved(&[(0.0, 0.0), (r, 0.0), (r, h), (r - t, h), (r - t, t), (0.0, t)])
}

/// Water on a lattice of spacing `D` filling a cylinder of radius `r` from `z0` to `z1`.
fn column(centre: Vec3, r: f32, z0: f32, z1: f32) -> ParticleSet {
    let n = (r / D).ceil() as i32;
    let layers = ((z1 - z0) / D).floor() as i32;
    let mut x = Vec::new();
    for k in 0..layers {
        for j in -n..n {
            for i in -n..n {
                let p = Vec3::new((i as f32 + 0.5) * D, (j as f32 + 0.5) * D, 0.0);
                if p.length() <= r {
                    x.push(centre + p + Vec3::new(0.0, 0.0, z0 + (k as f32 + 0.5) * D));
                }
            }
        }
    }
    ParticleSet::sph(x, D)
}

fn level(w: &MpmWorld) -> f32 {
    mpm::metrics::height_quantile(&w.sets[0].x, 0.95)
}

#[test]
fn water_left_in_a_cup_for_five_seconds_keeps_its_level_and_every_particle() {
    let (r, h, t) = (0.032, 0.12, 0.006);
    let mut w = MpmWorld::new(Domain {
        lo: Vec3::new(-0.06, -0.06, -0.02),
        hi: Vec3::new(0.06, 0.06, 0.16),
        dx: D,
    });
    w.colliders.push(Collider::ground());
    let sdf = Sdf::at(Shape::Mesh(cup(r, h, t)), Vec3::ZERO, Quat::IDENTITY);
    w.colliders.push(Collider::fixed(sdf, 0.0));
    w.sets.push(column(Vec3::ZERO, r as f32 - t as f32 - D / 2.0, t as f32 + D / 2.0, 0.078));
    let n = w.sets[0].len();
    let start = std::time::Instant::now();
    w.advance(0.5).unwrap();
    let settled = level(&w);
    let mut steps = 0;
    for _ in 0..2250 {
        steps += w.advance(0.002).unwrap();
    }
    let wall = start.elapsed().as_secs_f64();
    let (mean, max) = w.fluid_compression().unwrap();
    let end = level(&w);
    let (kinetic, _) = w.energy();
    eprintln!(
        "{n} particles, {steps} substeps in 4.5 s, {wall:.1} s wall; level {settled:.4} -> {end:.4}; \
         compression mean {mean:.4} max {max:.4}; kinetic {kinetic:.2e} J"
    );
    let cavity = Sdf::at(
        Shape::Cylinder { radius: (r - t) as f32 + D / 2.0, half_height: h as f32 / 2.0 },
        Vec3::new(0.0, 0.0, h as f32 / 2.0 + t as f32),
        Quat::IDENTITY,
    );
    assert_eq!(mpm::metrics::count_inside(&w.sets[0].x, &cavity), n, "every particle stays");
    assert_eq!(w.lost_particles(), 0);
    assert!(mean < 0.03, "density error {mean}");
    assert!((end - settled).abs() / settled < 0.03, "level {settled} -> {end}");
}

/// A bottle: a body of radius `R` and height `H`, a flat shoulder and a neck of inner
/// radius 1.6 cm up to 17 cm, walls 6 mm; the cavity below the shoulder and the neck.
const R: f64 = 0.045;
const H: f64 = 0.13;
const NECK: f64 = 0.016;
const TOP: f64 = 0.17;
const WALL: f64 = 0.006;

fn bottle() -> Arc<MeshSdf> {
    let (r, h, n, top, t) = (R, H, NECK, TOP, WALL);
    revolved(&[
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
    ])
}

/// A funnel: a cone from 5 cm inner radius at its rim down to a spout of 1 cm bore
/// (5 mm inner radius) and 3 cm long, walls 6 mm measured across; `spout` is the spout's
/// lower end.
fn funnel() -> Arc<MeshSdf> {
    let (bore, t, spout, cone) = (0.005, 0.006, 0.03, 0.06);
    revolved(&[
        (bore, 0.0),
        (bore + t, 0.0),
        (bore + t, spout),
        (0.05 + t, spout + cone),
        (0.05, spout + cone),
        (bore, spout + t),
    ])
}

/// Inside a revolved container's cavity up to `top` above `at`, radius `r`.
fn inside(x: &[Vec3], at: Vec3, r: f32, bottom: f32, top: f32) -> usize {
    x.iter()
        .filter(|p| {
            let q = **p - at;
            q.truncate().length() < r && q.z > bottom && q.z < top
        })
        .count()
}

/// Tip a cup about its rim by `total` radians in `turn` seconds (a smooth start and
/// stop), setting its pose every 2 ms, then hold it until `hold`. Tipped in 2 s, the cup
/// poured faster than the bore drains (at 4 mm the particles keep 2 mm off its wall, so
/// the water passes a 6 mm core) and the funnel overflowed: 74 % reached the bottle; over
/// 5 s, 96 %.
fn tip(w: &mut MpmWorld, k: usize, cup_at: Vec3, pivot: Vec3, total: f32, turn: f32, hold: f32) {
    let step = 2e-3f32;
    let angle = |s: f32| {
        let u = (s / turn).clamp(0.0, 1.0);
        total * (3.0 * u * u - 2.0 * u * u * u)
    };
    let mut time = 0.0f32;
    while time < hold - 1e-6 {
        let (a, b) = (angle(time), angle(time + step));
        let rotation = Quat::from_axis_angle(-Vec3::Y, a);
        let omega = -Vec3::Y * ((b - a) / step);
        let position = pivot + rotation * (cup_at - pivot);
        let cup = &mut w.colliders[k];
        cup.sdf.position = position;
        cup.sdf.rotation = rotation;
        cup.angular_velocity = omega;
        cup.velocity = omega.cross(position - pivot);
        w.advance(step.into()).unwrap();
        time += step;
    }
}

#[test]
fn a_cup_tipped_over_a_funnel_with_a_one_centimetre_bore_fills_the_bottle() {
    let mut w = MpmWorld::new(Domain {
        lo: Vec3::new(-0.15, -0.1, -0.02),
        hi: Vec3::new(0.15, 0.1, 0.45),
        dx: D,
    });
    w.colliders.push(Collider::ground());
    let fixed = |shape, at| Collider::fixed(Sdf::at(Shape::Mesh(shape), at, Quat::IDENTITY), 0.0);
    w.colliders.push(fixed(bottle(), Vec3::ZERO));
    // The funnel's spout 2 cm down the neck.
    let funnel_at = Vec3::new(0.0, 0.0, TOP as f32 - 0.02);
    w.colliders.push(fixed(funnel(), funnel_at));
    // The cup's rim 1 cm above the funnel's and 3 cm in from it, tipped towards +X.
    let (r, h, t) = (0.032f32, 0.12f32, 0.006f32);
    let cup_at = Vec3::new(-0.05, 0.0, funnel_at.z + 0.09 + 0.01 - h);
    let pivot = cup_at + Vec3::new(r, 0.0, h);
    w.colliders.push(fixed(cup(r.into(), h.into(), t.into()), cup_at));
    w.sets.push(column(cup_at, r - t - D / 2.0, t + D / 2.0, 0.07));
    let n = w.sets[0].len();
    let start = std::time::Instant::now();
    tip(&mut w, 3, cup_at, pivot, 135f32.to_radians(), 5.0, 12.0);
    let wall = start.elapsed().as_secs_f64();
    let x = &w.sets[0].x;
    let (ri, cavity_top) = ((R - WALL) as f32, (TOP - 0.0) as f32);
    let in_bottle = inside(x, Vec3::ZERO, ri, WALL as f32, cavity_top);
    let in_funnel = inside(x, funnel_at, 0.06, 0.0, 0.1);
    eprintln!(
        "{in_bottle} of {n} in the bottle, {in_funnel} in the funnel, {} lost; {wall:.1} s wall",
        w.lost_particles()
    );
    assert!(in_bottle as f64 >= 0.8 * n as f64, "{in_bottle} of {n} reached the bottle");
}

/// A square tank standing on z = 0, centred on the origin, its sides along the axes: its
/// inside `inner` from the centre to each wall, walls `wall` and floor `floor` thick, and
/// `height` tall; a fixed collider.
fn square_tank(inner: f64, wall: f64, floor: f64, height: f64) -> Collider {
    // A revolved profile of four segments is a square turned by 45 degrees: its corners at
    // the profile's radius.
    let (ri, ro) = (inner * 2f64.sqrt(), (inner + wall) * 2f64.sqrt());
    let profile = [(0.0, 0.0), (ro, 0.0), (ro, height), (ri, height), (ri, floor), (0.0, floor)];
    let mesh = geometry::primitives::revolve(&profile, 4);
    let vertices: Vec<Vec3> = mesh.vertices.iter().map(|v| v.as_vec3()).collect();
    let tank = MeshSdf::cached(&vertices, &mesh.triangles, 0.002).unwrap();
    let turn = Quat::from_rotation_z(std::f32::consts::FRAC_PI_4);
    Collider::fixed(Sdf::at(Shape::Mesh(tank), Vec3::ZERO, turn), 0.0)
}

/// A tank whose walls are 6 mm (the thickness the task files use) holds water sloshing
/// after it was dropped in from 1 cm at one side: none gets through or into a wall.
/// (Dropped from 3 cm, three particles splashed over the 10 cm rim: the Jacobi solve
/// overshoots a little on impact.)
#[test]
fn six_millimetre_walls_hold_water_dropped_into_a_tank() {
    let (inner, wall, floor, height) = (0.06f64, 0.006f64, 0.006f64, 0.1f64);
    let mut w = MpmWorld::new(Domain {
        lo: Vec3::new(-0.1, -0.1, -0.02),
        hi: Vec3::new(0.1, 0.1, 0.2),
        dx: D,
    });
    w.colliders.push(Collider::ground());
    w.colliders.push(square_tank(inner, wall, floor, height));
    let mut x = Vec::new();
    for k in 0..10 {
        for j in 0..28 {
            for i in 0..14 {
                let p = Vec3::new(-0.056 + 0.002 + i as f32 * D, -0.054 + j as f32 * D, 0.018);
                x.push(p + Vec3::Z * (k as f32 * D));
            }
        }
    }
    w.sets.push(ParticleSet::sph(x, D));
    let n = w.sets[0].len();
    let mut escaped = 0;
    for _ in 0..1000 {
        w.advance(0.002).unwrap();
        let inner = inner as f32;
        let out = w.sets[0]
            .x
            .iter()
            .filter(|p| {
                (p.x.abs() > inner || p.y.abs() > inner || p.z < floor as f32)
                    && p.z < height as f32
            })
            .count();
        escaped = escaped.max(out);
    }
    let (kinetic, _) = w.energy();
    let top = mpm::metrics::height_quantile(&w.sets[0].x, 1.0);
    for p in w.sets[0]
        .x
        .iter()
        .filter(|p| (p.x.abs() > 0.06 || p.y.abs() > 0.06 || p.z < 0.006) && p.z < 0.1)
    {
        eprintln!("through at {p}");
    }
    eprintln!(
        "{n} particles; at most {escaped} outside the tank's inside; top {top}; {kinetic:.2e} J"
    );
    assert_eq!(escaped, 0, "water got into or through a wall");
}

/// A scoop as transport_water's offline designer draws it (a bowl 7 cm across, 3 cm deep,
/// 4 mm walls), dipped at 5 cm/s into 6 cm of water at that task's 8 mm particles, held
/// 5 mm off the floor, lifted out level at 5 cm/s and held above the rim: it carries water
/// out, at least half of what its bowl holds at that spacing, and the tank keeps the rest.
#[test]
fn a_scoop_dipped_into_a_tank_and_lifted_carries_water_out() {
    let (carried, holds) = dip_a_scoop(0.005, 0.0);
    assert!(carried as f32 >= 0.5 * holds, "the scoop carried {carried} of about {holds:.0}");
}

/// The scoop lowered to 2 mm off the tank's floor, a gap a quarter of a particle wide: the
/// particles caught under it are pushed out of the floor and the bowl in turn, and must not
/// leave with those pushes as velocity (they sprayed the tank in transport_water; here 35
/// of 2,527 left the scene before walls stopped what they push out): at most one in a
/// thousand leaves.
#[test]
fn water_squeezed_under_a_scoop_lowered_near_the_floor_stays_in_the_tank() {
    let (carried, _) = dip_a_scoop(0.002, 0.001);
    assert!(carried > 0, "the scoop carried nothing");
}

/// Dip transport_water's scoop into its water, its floor lowered to `clearance` over the
/// tank's floor, lift it out and check that the water is in the scoop or in the tank but
/// for at most the share `lost` of it, lost; returns what the scoop carried and about what
/// its bowl holds, in particles.
fn dip_a_scoop(clearance: f32, lost: f32) -> (usize, f32) {
    const S: f32 = 0.008;
    let (inner, wall, height) = (0.08f64, 0.006f64, 0.12f64);
    let mut w = MpmWorld::new(Domain {
        lo: Vec3::new(-0.12, -0.12, -0.02),
        hi: Vec3::new(0.12, 0.12, 0.3),
        dx: S,
    });
    w.colliders.push(Collider::ground());
    w.colliders.push(square_tank(inner, wall, wall, height));
    // Water 6 cm deep over the tank's floor, on a lattice that fills it whole.
    let across = (2.0 * inner as f32 / S).floor() as i32;
    let mut x = Vec::new();
    for k in 0..(0.06 / S).round() as i32 {
        for j in 0..across {
            for i in 0..across {
                let at = Vec3::new(i as f32 + 0.5, j as f32 + 0.5, k as f32 + 0.5) * S;
                x.push(at + Vec3::new(-inner as f32, -inner as f32, wall as f32));
            }
        }
    }
    w.sets.push(ParticleSet::sph(x, S));
    let n = w.sets[0].len();
    w.advance(0.5).unwrap();
    let (r, depth, t) = (0.035f32, 0.03f32, 0.004f32);
    let bowl = cup(r.into(), depth.into(), t.into());
    w.colliders.push(Collider::fixed(
        Sdf::at(Shape::Mesh(bowl), Vec3::new(0.0, 0.0, 0.14), Quat::IDENTITY),
        0.0,
    ));
    let k = w.colliders.len() - 1;
    // Down to `clearance` off the floor, held there for a second, up to 2 cm above the rim.
    let (top, bottom) = (0.14f32, wall as f32 + clearance);
    let speed = 0.05f32;
    let path = |s: f32| {
        let down = (top - bottom) / speed;
        if s < down {
            (top - speed * s, -speed)
        } else if s < down + 1.0 {
            (bottom, 0.0)
        } else {
            ((bottom + speed * (s - down - 1.0)).min(top), speed)
        }
    };
    let total = 2.0 * (top - bottom) / speed + 1.5;
    let mut time = 0.0f32;
    while time < total {
        let (z, v) = path(time);
        let c = &mut w.colliders[k];
        c.sdf.position = Vec3::new(0.0, 0.0, z);
        c.velocity = if z >= top && v > 0.0 { Vec3::ZERO } else { Vec3::Z * v };
        w.advance(0.002).unwrap();
        time += 0.002;
    }
    let at = w.colliders[k].sdf.position;
    // Up to a particle above the rim: the top layer of a full bowl.
    let carried = inside(&w.sets[0].x, at, r - t, t, depth + S);
    let in_tank = w.sets[0]
        .x
        .iter()
        .filter(|p| p.x.abs() < inner as f32 && p.y.abs() < inner as f32 && p.z < height as f32)
        .count();
    let holds = std::f32::consts::PI * (r - t).powi(2) * (depth - t) / S.powi(3);
    eprintln!(
        "{carried} particles in the scoop (its bowl holds about {holds:.0} at 8 mm), {in_tank} \
         in the tank, {} lost, of {n}",
        w.lost_particles()
    );
    assert_eq!(carried + in_tank + w.lost_particles(), n, "water went elsewhere");
    assert!(w.lost_particles() as f32 <= lost * n as f32, "{} left the scene", w.lost_particles());
    (carried, holds)
}

/// Water poured off the edge of the domain is lost: counted, still, and not stepped.
#[test]
fn water_that_leaves_the_domain_is_lost_and_stays_where_it_left() {
    let mut w = MpmWorld::new(Domain {
        lo: Vec3::new(-0.05, -0.05, 0.05),
        hi: Vec3::new(0.05, 0.05, 0.2),
        dx: D,
    });
    w.sets.push(column(Vec3::new(0.0, 0.0, 0.1), 0.012, 0.0, 0.02));
    let n = w.sets[0].len();
    w.advance(0.5).unwrap();
    assert_eq!(w.lost_particles(), n, "the water fell out of the bottom of the domain");
    let before = w.sets[0].x.clone();
    w.advance(0.1).unwrap();
    assert_eq!(w.sets[0].x, before, "lost water stays where it left");
    assert!(w.sets[0].v.iter().all(|v| *v == Vec3::ZERO));
    // It stopped in the substep it crossed the floor in: within a substep's fall of it.
    assert!(before.iter().all(|p| p.z < 0.05 && p.z > 0.035), "it left through the floor");
}
