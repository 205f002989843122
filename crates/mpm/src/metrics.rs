//! Measurements the task metrics read off particles: heights, connected pieces, a two-way
//! split by k-means, and how many particles lie inside a container.

use glam::Vec3;

use crate::collider::Sdf;

/// The `q`-quantile (0..=1) of particle heights: 1 is the highest particle; a little below 1
/// ignores a few stray particles.
pub fn height_quantile(x: &[Vec3], q: f64) -> f32 {
    if x.is_empty() {
        return 0.0;
    }
    let mut z: Vec<f32> = x.iter().map(|p| p.z).collect();
    z.sort_by(f32::total_cmp);
    let at = ((z.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    z[at]
}

/// One connected piece of material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    pub particles: usize,
    pub mass: f64,
    pub centroid: Vec3,
}

/// Connected pieces: particles binned into cells of size `cell`, occupied cells joined
/// across faces, edges and corners (26-neighbourhood); largest piece first.
pub fn pieces(x: &[Vec3], mass: f32, cell: f32) -> Vec<Piece> {
    use std::collections::HashMap;
    let key = |p: Vec3| {
        let q = (p / cell).floor();
        (q.x as i64, q.y as i64, q.z as i64)
    };
    let mut cells: HashMap<(i64, i64, i64), usize> = HashMap::new();
    for p in x {
        let n = cells.len();
        cells.entry(key(*p)).or_insert(n);
    }
    // Union-find over cells.
    let mut parent: Vec<usize> = (0..cells.len()).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for (&(cx, cy, cz), &i) in &cells {
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(&j) = cells.get(&(cx + dx, cy + dy, cz + dz)) {
                        let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                        parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
    }
    let mut by_root: HashMap<usize, (usize, Vec3)> = HashMap::new();
    for p in x {
        let root = find(&mut parent, cells[&key(*p)]);
        let e = by_root.entry(root).or_insert((0, Vec3::ZERO));
        e.0 += 1;
        e.1 += *p;
    }
    let mut out: Vec<Piece> = by_root
        .into_values()
        .map(|(n, sum)| Piece {
            particles: n,
            mass: f64::from(mass) * n as f64,
            centroid: sum / n as f32,
        })
        .collect();
    out.sort_by(|a, b| b.particles.cmp(&a.particles).then(a.centroid.x.total_cmp(&b.centroid.x)));
    out
}

/// Two-means clustering of the particles (Lloyd's iterations from the two particles farthest
/// apart along the principal spread, so the result depends only on the particles).
pub fn kmeans2(x: &[Vec3]) -> (Vec3, Vec3) {
    if x.is_empty() {
        return (Vec3::ZERO, Vec3::ZERO);
    }
    let mean = x.iter().copied().sum::<Vec3>() / x.len() as f32;
    let far = x
        .iter()
        .copied()
        .max_by(|a, b| (*a - mean).length_squared().total_cmp(&(*b - mean).length_squared()))
        .unwrap_or(mean);
    let other = x
        .iter()
        .copied()
        .max_by(|a, b| (*a - far).length_squared().total_cmp(&(*b - far).length_squared()))
        .unwrap_or(mean);
    let (mut c1, mut c2) = (far, other);
    for _ in 0..50 {
        let (mut s1, mut n1, mut s2, mut n2) = (Vec3::ZERO, 0usize, Vec3::ZERO, 0usize);
        for p in x {
            if (*p - c1).length_squared() <= (*p - c2).length_squared() {
                s1 += *p;
                n1 += 1;
            } else {
                s2 += *p;
                n2 += 1;
            }
        }
        let (new1, new2) =
            (if n1 > 0 { s1 / n1 as f32 } else { c1 }, if n2 > 0 { s2 / n2 as f32 } else { c2 });
        if new1 == c1 && new2 == c2 {
            break;
        }
        (c1, c2) = (new1, new2);
    }
    (c1, c2)
}

/// Particles inside a shape (a container's cavity, as an SDF).
pub fn count_inside(x: &[Vec3], cavity: &Sdf) -> usize {
    x.iter().filter(|p| cavity.distance(**p) < 0.0).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(lo: Vec3, hi: Vec3, step: f32) -> Vec<Vec3> {
        let n = ((hi - lo) / step).round();
        let mut out = Vec::new();
        for k in 0..n.z as usize {
            for j in 0..n.y as usize {
                for i in 0..n.x as usize {
                    out.push(lo + Vec3::new(i as f32, j as f32, k as f32) * step);
                }
            }
        }
        out
    }

    #[test]
    fn two_separate_blocks_are_two_pieces_and_kmeans_finds_them() {
        let mut x = cloud(Vec3::ZERO, Vec3::new(0.05, 0.02, 0.02), 0.005);
        let right = cloud(Vec3::new(0.07, 0.0, 0.0), Vec3::new(0.12, 0.02, 0.02), 0.005);
        x.extend(&right);
        let p = pieces(&x, 0.001, 0.006);
        assert_eq!(p.len(), 2, "{p:?}");
        assert_eq!(p[0].particles, p[1].particles);
        let (a, b) = kmeans2(&x);
        let (lo, hi) = if a.x < b.x { (a, b) } else { (b, a) };
        assert!((lo.x - 0.0225).abs() < 1e-3 && (hi.x - 0.0925).abs() < 1e-3, "{lo} {hi}");
        // Touching blocks are one piece.
        let joined = [
            cloud(Vec3::ZERO, Vec3::new(0.05, 0.02, 0.02), 0.005),
            cloud(Vec3::new(0.05, 0.0, 0.0), Vec3::new(0.1, 0.02, 0.02), 0.005),
        ]
        .concat();
        assert_eq!(pieces(&joined, 0.001, 0.006).len(), 1);
    }

    #[test]
    fn heights_and_cavity_counts() {
        let x = cloud(Vec3::ZERO, Vec3::new(0.02, 0.02, 0.1), 0.005);
        assert!((height_quantile(&x, 1.0) - 0.095).abs() < 1e-6);
        let cavity = Sdf::cuboid(
            Vec3::new(0.01, 0.01, 0.025),
            Vec3::new(0.1, 0.1, 0.026),
            glam::Quat::IDENTITY,
        );
        assert_eq!(count_inside(&x, &cavity), x.iter().filter(|p| p.z < 0.051).count());
    }
}
