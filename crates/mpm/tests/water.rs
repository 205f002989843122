//! Water in real containers: a cup (a revolved mesh, so a sampled SDF collider) holds 5k
//! particles for 2 s, a tank whose walls are one grid cell thin holds its water still, and
//! tipping the cup over a bowl pours most of it in, over 5 s of simulation in which the
//! energy stays bounded.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::sync::Arc;

use glam::{Quat, Vec3};
use mpm::{Collider, Domain, Material, MeshSdf, MpmWorld, ParticleSet, Sdf, Shape};

const DX: f32 = 0.005;

/// A cup (or bowl) of outer radius `r`, height `h` and wall `t`, standing on z = 0 in its
/// own frame: the profile revolved about Z, counter-clockwise with the solid on its left.
fn container(r: f64, h: f64, t: f64) -> Arc<MeshSdf> {
    let profile = [(0.0, 0.0), (r, 0.0), (r, h), (r - t, h), (r - t, t), (0.0, t)];
    let mesh = geometry::primitives::revolve(&profile, 48);
    let vertices: Vec<Vec3> = mesh.vertices.iter().map(|v| v.as_vec3()).collect();
    MeshSdf::cached(&vertices, &mesh.triangles, DX / 2.0).unwrap()
}

/// The inside of a container placed at `at` (its bottom centre), a little inflated: a
/// particle pressed against the wall lies on it, not inside it.
fn cavity(r: f32, h: f32, t: f32, at: Vec3, rotation: Quat) -> Sdf {
    let half = (h - t) / 2.0 + DX / 2.0;
    let shape = Shape::Cylinder { radius: r - t + DX / 2.0, half_height: half };
    Sdf::at(shape, at + rotation * Vec3::new(0.0, 0.0, t + (h - t) / 2.0), rotation)
}

/// Water on a lattice filling a cylinder of radius `r` from `z0` to `z1` about `centre`.
fn water_column(centre: Vec3, r: f32, z0: f32, z1: f32) -> ParticleSet {
    let spacing = DX / 2.0;
    let n = (r / spacing).ceil() as i32;
    let mut x = Vec::new();
    let layers = ((z1 - z0) / spacing).round() as i32;
    for k in 0..layers {
        for j in -n..n {
            for i in -n..n {
                let p = Vec3::new((i as f32 + 0.5) * spacing, (j as f32 + 0.5) * spacing, 0.0);
                if p.length() < r {
                    x.push(centre + p + Vec3::new(0.0, 0.0, z0 + (k as f32 + 0.5) * spacing));
                }
            }
        }
    }
    ParticleSet::at(Material::water(), x, spacing.powi(3))
}

const CUP: (f32, f32, f32) = (0.035, 0.08, 0.006);

#[test]
fn a_cup_holds_its_water_for_two_seconds() {
    let (r, h, t) = CUP;
    let mut w = MpmWorld::new(Domain {
        lo: Vec3::new(-0.06, -0.06, -0.02),
        hi: Vec3::new(0.06, 0.06, 0.12),
        dx: DX,
    });
    let cup = container(r.into(), h.into(), t.into());
    w.colliders.push(Collider::ground());
    w.colliders.push(Collider::fixed(Sdf::at(Shape::Mesh(cup), Vec3::ZERO, Quat::IDENTITY), 0.2));
    w.sets.push(water_column(Vec3::ZERO, r - t - DX / 2.0, t + 0.001, t + 0.036));
    let n = w.sets[0].len();
    assert!((4800..5400).contains(&n), "{n} particles");
    let m0 = w.total_mass();
    w.advance(2.0).unwrap();
    let inside =
        mpm::metrics::count_inside(&w.sets[0].x, &cavity(r, h, t, Vec3::ZERO, Quat::IDENTITY));
    eprintln!("{} of {n} escaped the cup", n - inside);
    assert!(inside as f64 >= 0.995 * n as f64, "{} of {n} escaped", n - inside);
    assert_eq!(w.total_mass(), m0);
    // At rest and at its volume: a weakly compressible liquid, not a gas.
    let (kinetic, _) = w.energy();
    assert!(kinetic < 1e-4, "still moving: {kinetic} J");
    let v0 = n as f64 * f64::from(w.sets[0].volume);
    let v = w.sets[0].current_volume();
    assert!((v - v0).abs() / v0 < 0.02, "volume {v0} -> {v}");
}

/// A tank's walls as thin as the grid's cells (the transport task's: 1 cm walls on a 1 cm
/// grid) hold water at rest at its level. Nodes in the middle of such a wall took the
/// normal of its far face and let the water flow in: it sank into a layer on the floor
/// and gained energy (8 J in 2.5 s) until it sprayed out.
#[test]
fn a_tank_with_walls_one_cell_thin_holds_its_water_still() {
    let dx = 0.01f32;
    // A square tank (a 4-sided revolve turned 45 degrees): inside 23 x 23 cm above a 4 cm
    // floor, walls 1 cm.
    let (inner, wall, floor, height) = (0.115f64, 0.01f64, 0.04f64, 0.14f64);
    let (ri, ro) = (inner * 2f64.sqrt(), (inner + wall) * 2f64.sqrt());
    let profile = [(0.0, 0.0), (ro, 0.0), (ro, height), (ri, height), (ri, floor), (0.0, floor)];
    let mesh = geometry::primitives::revolve(&profile, 4);
    let vertices: Vec<Vec3> = mesh.vertices.iter().map(|v| v.as_vec3()).collect();
    let tank = MeshSdf::cached(&vertices, &mesh.triangles, dx / 4.0).unwrap();
    let mut w = MpmWorld::new(Domain {
        lo: Vec3::new(-0.24, -0.24, -0.03),
        hi: Vec3::new(0.24, 0.24, 0.3),
        dx,
    });
    w.colliders.push(Collider::ground());
    let turn = Quat::from_rotation_z(std::f32::consts::FRAC_PI_4);
    w.colliders.push(Collider::fixed(Sdf::at(Shape::Mesh(tank), Vec3::ZERO, turn), 0.2));
    let (lo, hi) = (Vec3::new(-0.11, -0.08, 0.04), Vec3::new(0.11, 0.08, 0.10));
    w.sets.push(ParticleSet::block(Material::water(), lo, hi, dx, 2));
    w.advance(2.5).unwrap();
    let x = &w.sets[0].x;
    let inner = inner as f32;
    let out = x.iter().filter(|p| p.x.abs() > inner || p.y.abs() > inner || p.z < 0.039).count();
    let mean_z = x.iter().map(|p| p.z).sum::<f32>() / x.len() as f32;
    // 2.1 L over 23 x 23 cm stands 4 cm deep: its centre of mass 2 cm above the floor.
    let level = 0.04 + (hi - lo).element_product() / (2.0 * inner).powi(2) / 2.0;
    let (kinetic, _) = w.energy();
    eprintln!("{out} escaped; centre of mass at {mean_z:.4} m (level {level:.4}); {kinetic:.2e} J");
    assert_eq!(out, 0, "{out} particles left the tank");
    assert!((mean_z - level).abs() < 0.003, "centre of mass at {mean_z} m, not {level}");
    assert!(kinetic < 1e-4, "still moving: {kinetic} J");
}

#[test]
fn tipping_the_cup_pours_into_the_bowl_and_the_energy_stays_bounded() {
    let (r, h, t) = CUP;
    let mut w = MpmWorld::new(Domain {
        lo: Vec3::new(-0.07, -0.1, -0.02),
        hi: Vec3::new(0.2, 0.1, 0.2),
        dx: DX,
    });
    // The bowl on the ground beside the cup; the cup held up with its bottom at 6 cm.
    let (br, bh, bt) = (0.075f32, 0.045f32, 0.006f32);
    let bowl_at = Vec3::new(0.1, 0.0, 0.0);
    let cup_at = Vec3::new(0.0, 0.0, 0.06);
    w.colliders.push(Collider::ground());
    w.colliders.push(Collider::fixed(
        Sdf::at(Shape::Mesh(container(br.into(), bh.into(), bt.into())), bowl_at, Quat::IDENTITY),
        0.2,
    ));
    let cup = Shape::Mesh(container(r.into(), h.into(), t.into()));
    w.colliders.push(Collider::fixed(Sdf::at(cup, cup_at, Quat::IDENTITY), 0.2));
    w.sets.push(water_column(cup_at, r - t - DX / 2.0, t + 0.001, t + 0.036));
    let n = w.sets[0].len();
    let m0 = w.total_mass();
    let (k0, p0) = w.energy();
    let e0 = k0 + p0;

    // Turn the cup by 120 degrees about the rim edge facing the bowl, in 1.5 s, with
    // a smooth start and stop, then hold it there until 5 s. Its pose is set every
    // millisecond and it moves on with its velocities in between.
    let pivot = cup_at + Vec3::new(r, 0.0, h);
    let total = 120f32.to_radians();
    let (turn, hold, step) = (1.5f32, 5.0f32, 1e-3f32);
    let angle = |s: f32| {
        let u = (s / turn).clamp(0.0, 1.0);
        total * (3.0 * u * u - 2.0 * u * u * u)
    };
    let mut highest = e0;
    let mut fastest = 0.0f32;
    let mut time = 0.0f32;
    while time < hold - 1e-6 {
        let (a, b) = (angle(time), angle(time + step));
        // Positive turns about -Y tip the cup's top towards +X, the bowl.
        let rotation = Quat::from_axis_angle(-Vec3::Y, a);
        let omega = -Vec3::Y * ((b - a) / step);
        let position = pivot + rotation * (cup_at - pivot);
        let cup = &mut w.colliders[2];
        cup.sdf.position = position;
        cup.sdf.rotation = rotation;
        cup.angular_velocity = omega;
        cup.velocity = omega.cross(position - pivot);
        w.advance(step.into()).unwrap();
        time += step;
        let (k, p) = w.energy();
        highest = highest.max(k + p);
        fastest = fastest.max(w.sets[0].v.iter().map(|v| v.length()).fold(0.0, f32::max));
    }
    assert_eq!(w.total_mass(), m0);
    let x = &w.sets[0].x;
    let in_bowl = mpm::metrics::count_inside(x, &cavity(br, bh, bt, bowl_at, Quat::IDENTITY));
    let final_rotation = Quat::from_axis_angle(-Vec3::Y, total);
    let cup_now = pivot + final_rotation * (cup_at - pivot);
    let in_cup = mpm::metrics::count_inside(x, &cavity(r, h, t, cup_now, final_rotation));
    assert!(
        in_bowl as f64 > 0.8 * n as f64,
        "{in_bowl} of {n} reached the bowl, {in_cup} left in the cup"
    );
    // Bounded energy: the water gains no more than the cup can give it by lifting it
    // (at most the rise of the cup's bottom), and nothing moves faster than a fall from
    // the top of the domain.
    let rise = (cup_now.z - cup_at.z).max(0.0);
    let bound = e0 + m0 * 9.81 * f64::from(rise) + 0.1 * e0.abs();
    let fall = (2.0 * 9.81 * 0.2f32).sqrt();
    eprintln!(
        "{in_bowl} of {n} in the bowl, {in_cup} in the cup; energy {e0:.4} J -> at most {highest:.4} J (bound {bound:.4}); fastest {fastest:.2} m/s"
    );
    assert!(highest < bound, "energy rose from {e0} J to {highest} J (bound {bound})");
    assert!(fastest < 1.5 * fall, "a particle reached {fastest} m/s");
    let (k, _) = w.energy();
    assert!(k < 1e-3, "the water has not settled: {k} J");
}
