//! CSG through the grid against exact volumes: the result is closed, one piece, within the
//! 3000-face budget, free of folds, and its volume is within 2 % of the analytic solid.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use std::f64::consts::PI;

use geometry::glam::DVec3;
use geometry::{Axis, Grid, Mesh, Primitive, topology};

const FACES: usize = 3000;

fn check(name: &str, mesh: &Mesh, exact: f64) {
    let t = topology(mesh);
    assert!(t.watertight, "{name}: not watertight: {t:?}");
    assert!(t.manifold, "{name}: not manifold: {t:?}");
    assert_eq!(t.components, 1, "{name}: {t:?}");
    assert_eq!(geometry::folded_edges(mesh), 0, "{name}: folds over itself");
    assert!(mesh.face_count() <= FACES, "{name}: {} faces", mesh.face_count());
    let v = mesh.signed_volume();
    let err = (v - exact).abs() / exact;
    println!(
        "{name}: {} faces, volume {v:.6e} vs {exact:.6e} ({:.3} %)",
        mesh.face_count(),
        err * 100.0
    );
    assert!(err < 0.02, "{name}: volume {v} vs exact {exact} ({:.2} %)", err * 100.0);
}

#[test]
fn cube_minus_cylinder() {
    let cube = Primitive::Cube { size: [0.1, 0.1, 0.04] };
    let hole = Primitive::Cylinder { radius: 0.02, height: 0.06 };
    let mesh = geometry::grid::subtract(&cube.mesh(8), &hole.mesh(128), 256, Some(FACES));
    check("cube - cylinder", &mesh, cube.volume() - PI * 0.02 * 0.02 * 0.04);
}

#[test]
fn tube() {
    let tube = Primitive::Tube { outer_radius: 0.03, length: 0.12, thickness: 0.004 };
    let mut grid = Grid::empty(tube.mesh(128).aabb(), 256);
    grid.add_mesh(&tube.mesh(128));
    check("tube", &grid.to_mesh(Some(FACES)), tube.volume());
}

#[test]
fn ring() {
    let ring = Primitive::Ring { radius: 0.05, thickness: 0.012 };
    let mesh = geometry::grid::union(&[ring.mesh(128)], 256, Some(FACES));
    check("ring", &mesh, ring.volume());
}

#[test]
fn union_of_touching_parts() {
    let board = Primitive::Cube { size: [0.12, 0.12, 0.01] };
    let handle = Primitive::Cylinder { radius: 0.015, height: 0.08 };
    let parts = [board.mesh(8), handle.mesh(128).translated(DVec3::new(0.0, 0.0, 0.045))];
    let mesh = geometry::grid::union(&parts, 256, Some(FACES));
    check("board + handle", &mesh, board.volume() + handle.volume());
}

#[test]
fn overlapping_parts_count_once() {
    let a = Primitive::Cube { size: [0.1, 0.1, 0.1] };
    let parts = [a.mesh(8), a.mesh(8).translated(DVec3::new(0.05, 0.0, 0.0))];
    let mesh = geometry::grid::union(&parts, 256, Some(FACES));
    check("overlapping cubes", &mesh, 0.15 * 0.1 * 0.1);
}

#[test]
fn separate_parts_stay_separate() {
    let a = Primitive::Ball { radius: 0.03 }.mesh(64);
    let mesh = geometry::grid::union(&[a.clone(), a.translated(DVec3::X * 0.1)], 256, Some(FACES));
    assert_eq!(topology(&mesh).components, 2);
}

#[test]
fn cut_splits_at_the_plane_and_keeps_the_volume() {
    let ball = Primitive::Ball { radius: 0.05 };
    let mut grid = Grid::empty(ball.mesh(128).aabb(), 192);
    grid.add_mesh(&ball.mesh(128));
    let (below, above) = grid.cut(Axis::Z, 0.0);
    let (lo, hi) = (below.to_mesh(Some(FACES)), above.to_mesh(Some(FACES)));
    check("lower half ball", &lo, ball.volume() / 2.0);
    check("upper half ball", &hi, ball.volume() / 2.0);
    assert!(lo.aabb().max.z < 1e-3 && hi.aabb().min.z > -1e-3);
}

#[test]
fn concave_and_nested_meshes_voxelise_by_winding() {
    // A hollow shell as one mesh: an outer ball with an inward-wound inner ball.
    let outer = Primitive::Ball { radius: 0.05 }.mesh(96);
    let mut inner = Primitive::Ball { radius: 0.04 }.mesh(96);
    inner.flip_winding();
    let mut shell = outer;
    shell.append(&inner);
    let mut grid = Grid::empty(shell.aabb(), 128);
    grid.add_mesh(&shell);
    assert!(!grid.is_occupied(DVec3::ZERO), "the cavity is empty");
    assert!(grid.is_occupied(DVec3::new(0.045, 0.0, 0.0)), "the wall is solid");
    assert!(!grid.is_occupied(DVec3::new(0.06, 0.0, 0.0)));
}

#[test]
fn the_same_input_gives_the_same_mesh() {
    let parts = [Primitive::Ring { radius: 0.05, thickness: 0.01 }.mesh(96)];
    let a = geometry::grid::union(&parts, 200, Some(FACES));
    let b = geometry::grid::union(&parts, 200, Some(FACES));
    assert_eq!(a, b);
}

#[test]
fn the_papers_fixed_unit_grid_builds_a_ball() {
    let ball = Primitive::Ball { radius: 0.1 };
    let mut grid = Grid::unit_cube();
    assert_eq!(grid.resolution, 256);
    grid.add_mesh(&ball.mesh(128).translated(DVec3::new(0.2, -0.1, 0.0)));
    let mesh = grid.to_mesh(Some(FACES));
    check("ball on the unit grid", &mesh, ball.volume());
    assert!((mesh.position() - DVec3::new(0.2, -0.1, 0.0)).length() < 1e-3);
}

#[test]
fn a_cached_decomposition_is_the_one_a_fresh_decomposition_makes() {
    let mesh = Primitive::Ring { radius: 0.05, thickness: 0.012 }.mesh(32);
    let params = geometry::DecompositionParams::default();
    let first = geometry::convex_decomposition_cached(&mesh, &params);
    let again = geometry::convex_decomposition_cached(&mesh, &params);
    assert!(std::sync::Arc::ptr_eq(&first, &again), "the second call decomposed again");
    assert_eq!(*first, geometry::convex_decomposition(&mesh, &params));
    assert!(!first.is_empty());
}

/// A box's corners and points strewn over its faces, each off its face by up to a hundredth
/// of a millimetre (as a voxelised surface leaves them): the hull within a quarter of a
/// millimetre is the box's eight corners, and every point lies within that of it.
#[test]
fn a_hull_within_a_tolerance_drops_the_noise_on_a_face() {
    let half = DVec3::new(0.06, 0.06, 0.005);
    let mut points: Vec<DVec3> = (0..8)
        .map(|k| {
            let s = |b: usize| if k & b == 0 { -1.0 } else { 1.0 };
            half * DVec3::new(s(1), s(2), s(4))
        })
        .collect();
    let mut noise = 0.37f64;
    let mut next = move || {
        noise = (noise * 997.0 + 0.1234).fract();
        noise * 2.0 - 1.0
    };
    for _ in 0..200 {
        let (u, v, w) = (next(), next(), next() * 1e-5);
        points.push(DVec3::new(u * half.x, v * half.y, half.z + w));
        points.push(DVec3::new(u * half.x, v * half.y, -half.z - w));
        points.push(DVec3::new(half.x + w, u * half.y, v * half.z));
    }
    let noisy = geometry::convex_hull(&points).unwrap();
    assert!(noisy.vertices.len() > 20, "the plain hull keeps the noise: {}", noisy.vertices.len());
    let hull = geometry::convex_hull_within(&points, 2.5e-4).unwrap();
    assert_eq!(hull.vertices.len(), 8, "{:?}", hull.vertices);
    for p in &points {
        let out = hull
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| hull.vertices[i as usize]);
                (*p - a).dot((b - a).cross(c - a).normalize())
            })
            .fold(f64::MIN, f64::max);
        assert!(out <= 2.5e-4, "{p} is {out} m outside");
    }
    assert!((hull.volume() - 8.0 * half.x * half.y * half.z).abs() < 1e-9, "{}", hull.volume());
}
