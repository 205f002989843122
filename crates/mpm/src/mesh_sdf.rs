//! Signed distance fields of closed triangle meshes, sampled on a grid in the mesh's own
//! frame and read back by trilinear interpolation; built once per mesh and spacing and
//! cached by a hash of both, since every rollout of one tool asks for the same field.

use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};

use glam::Vec3;
use parry3d::query::PointQuery;
use parry3d::shape::{TriMesh, TriMeshFlags};
use rayon::prelude::*;

/// Why a mesh has no distance field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshSdfError {
    #[error("the mesh has no triangles")]
    Empty,
    #[error("a triangle refers to vertex {index}, but the mesh has {count} vertices")]
    BadIndex { index: u32, count: usize },
    #[error("spacing must be finite and positive, got {0}")]
    BadSpacing(f32),
    #[error("the mesh is not a closed, consistently oriented surface: {0}")]
    NotClosed(String),
    #[error("the field would need {0} samples; coarsen the spacing or shrink the mesh")]
    TooLarge(usize),
}

/// The sampled field: `values[i + n.x * (j + n.y * k)]` is the signed distance at
/// `origin + (i, j, k) * spacing`, negative inside.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSdf {
    origin: Vec3,
    spacing: f32,
    dims: [usize; 3],
    values: Vec<f32>,
    /// Radius of a ball about the frame's origin holding the whole grid.
    bound: f32,
    /// What the field was built from (mesh and spacing), for the cache.
    hash: u64,
}

/// Samples kept beyond the mesh's bounding box on each side, so the field is positive at
/// the grid's border.
const MARGIN: usize = 3;
/// At most this many samples in one field (64 MB of f32).
const MAX_SAMPLES: usize = 16 << 20;
/// Fields kept by [`MeshSdf::cached`]; the oldest goes first.
const CACHE_SIZE: usize = 32;

static CACHE: Mutex<Vec<Arc<MeshSdf>>> = Mutex::new(Vec::new());

impl MeshSdf {
    /// The field of the closed mesh (`vertices`, `triangles`, outward winding) sampled at
    /// `spacing`. Signs come from parry's angle-weighted pseudo-normals.
    pub fn new(
        vertices: &[Vec3],
        triangles: &[[u32; 3]],
        spacing: f32,
    ) -> Result<MeshSdf, MeshSdfError> {
        if triangles.is_empty() {
            return Err(MeshSdfError::Empty);
        }
        if !(spacing.is_finite() && spacing > 0.0) {
            return Err(MeshSdfError::BadSpacing(spacing));
        }
        if let Some(&index) = triangles.iter().flatten().find(|&&i| i as usize >= vertices.len()) {
            return Err(MeshSdfError::BadIndex { index, count: vertices.len() });
        }
        let lo = vertices.iter().copied().fold(Vec3::splat(f32::INFINITY), Vec3::min);
        let hi = vertices.iter().copied().fold(Vec3::splat(f32::NEG_INFINITY), Vec3::max);
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(MeshSdfError::NotClosed("a vertex is not finite".into()));
        }
        let origin = lo - Vec3::splat(MARGIN as f32 * spacing);
        let n = ((hi - lo) / spacing).ceil() + Vec3::splat(2.0 * MARGIN as f32 + 1.0);
        let dims = [n.x as usize, n.y as usize, n.z as usize];
        let samples = dims[0].saturating_mul(dims[1]).saturating_mul(dims[2]);
        if samples > MAX_SAMPLES {
            return Err(MeshSdfError::TooLarge(samples));
        }
        let mesh =
            TriMesh::with_flags(vertices.to_vec(), triangles.to_vec(), TriMeshFlags::ORIENTED)
                .map_err(|e| MeshSdfError::NotClosed(format!("{e:?}")))?;
        if mesh.pseudo_normals().is_none() {
            return Err(MeshSdfError::NotClosed("no pseudo-normals (open or non-manifold)".into()));
        }
        let plane = dims[0] * dims[1];
        let mut values = vec![0.0f32; samples];
        values.par_chunks_mut(plane).enumerate().for_each(|(k, layer)| {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let p = origin + Vec3::new(i as f32, j as f32, k as f32) * spacing;
                    let proj = mesh.project_local_point(p, false);
                    let d = (proj.point - p).length();
                    layer[i + dims[0] * j] = if proj.is_inside { -d } else { d };
                }
            }
        });
        let far = origin + Vec3::new(dims[0] as f32, dims[1] as f32, dims[2] as f32) * spacing;
        let bound = origin.abs().max(far.abs()).length();
        Ok(MeshSdf {
            origin,
            spacing,
            dims,
            values,
            bound,
            hash: fingerprint(vertices, triangles, spacing),
        })
    }

    /// [`MeshSdf::new`], reusing a field built earlier in this process from the same mesh
    /// and spacing.
    pub fn cached(
        vertices: &[Vec3],
        triangles: &[[u32; 3]],
        spacing: f32,
    ) -> Result<Arc<MeshSdf>, MeshSdfError> {
        let hash = fingerprint(vertices, triangles, spacing);
        let lookup = |cache: &Vec<Arc<MeshSdf>>| cache.iter().find(|s| s.hash == hash).cloned();
        if let Some(found) = lookup(&CACHE.lock().unwrap_or_else(|e| e.into_inner())) {
            return Ok(found);
        }
        // Built outside the lock: two threads may both build a new field, and both get
        // identical ones.
        let built = Arc::new(MeshSdf::new(vertices, triangles, spacing)?);
        let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(found) = lookup(&cache) {
            return Ok(found);
        }
        if cache.len() >= CACHE_SIZE {
            cache.remove(0);
        }
        cache.push(built.clone());
        Ok(built)
    }

    pub fn spacing(&self) -> f32 {
        self.spacing
    }

    pub fn bound(&self) -> f32 {
        self.bound
    }

    /// Where the local point `p` falls: the first of the eight samples about it (its grid
    /// coordinates, clamped to the grid), its fractions of a cell past them, and how far
    /// it lies outside the grid's box (zero inside), m.
    fn cell(&self, p: Vec3) -> ([usize; 3], Vec3, Vec3) {
        let g = (p - self.origin) / self.spacing;
        let top = Vec3::new(self.dims[0] as f32, self.dims[1] as f32, self.dims[2] as f32) - 1.0;
        let clamped = g.clamp(Vec3::ZERO, top);
        let base = clamped.floor().min(top - 1.0).max(Vec3::ZERO);
        let at = [base.x as usize, base.y as usize, base.z as usize];
        (at, clamped - base, (g - clamped) * self.spacing)
    }

    /// The sample `(a, b, c)` cells on from `at`.
    fn sample(&self, at: [usize; 3], a: usize, b: usize, c: usize) -> f32 {
        self.values[(at[0] + a) + self.dims[0] * ((at[1] + b) + self.dims[1] * (at[2] + c))]
    }

    /// The signed distance alone at the local point `p`: the same number as `query`'s,
    /// summed in the same order, without the gradient.
    pub fn distance(&self, p: Vec3) -> f32 {
        let (at, f, outside) = self.cell(p);
        let mut value = 0.0;
        for c in 0..2 {
            let wz = if c == 1 { f.z } else { 1.0 - f.z };
            for b in 0..2 {
                let wy = if b == 1 { f.y } else { 1.0 - f.y };
                for a in 0..2 {
                    let wx = if a == 1 { f.x } else { 1.0 - f.x };
                    value += self.sample(at, a, b, c) * wx * wy * wz;
                }
            }
        }
        if outside != Vec3::ZERO {
            return value.max(0.0) + outside.length();
        }
        value
    }

    /// Signed distance and outward unit normal (the field's gradient) at the local point
    /// `p`, trilinear inside the grid; outside it, the distance to the grid's box plus the
    /// border value, pointing away from the box.
    pub fn query(&self, p: Vec3) -> (f32, Vec3) {
        let (at, f, outside) = self.cell(p);
        let mut value = 0.0;
        let mut grad = Vec3::ZERO;
        for c in 0..2 {
            let wz = if c == 1 { f.z } else { 1.0 - f.z };
            let dz = if c == 1 { 1.0 } else { -1.0 };
            for b in 0..2 {
                let wy = if b == 1 { f.y } else { 1.0 - f.y };
                let dy = if b == 1 { 1.0 } else { -1.0 };
                for a in 0..2 {
                    let wx = if a == 1 { f.x } else { 1.0 - f.x };
                    let dx = if a == 1 { 1.0 } else { -1.0 };
                    let v = self.sample(at, a, b, c);
                    value += v * wx * wy * wz;
                    grad += Vec3::new(dx * wy * wz, wx * dy * wz, wx * wy * dz) * v;
                }
            }
        }
        if outside != Vec3::ZERO {
            return (value.max(0.0) + outside.length(), outside.normalize());
        }
        (value, grad.normalize_or(Vec3::Z))
    }
}

/// A hash of the mesh and spacing that does not depend on the process (std's SipHash with
/// its fixed default keys).
fn fingerprint(vertices: &[Vec3], triangles: &[[u32; 3]], spacing: f32) -> u64 {
    let mut h = std::hash::DefaultHasher::new();
    spacing.to_bits().hash(&mut h);
    vertices.len().hash(&mut h);
    for v in vertices {
        v.to_array().map(f32::to_bits).hash(&mut h);
    }
    triangles.hash(&mut h);
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed box mesh, outward winding, as 12 triangles.
    fn box_mesh(half: Vec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let v: Vec<Vec3> = (0..8)
            .map(|i| {
                Vec3::new(
                    if i & 1 == 0 { -half.x } else { half.x },
                    if i & 2 == 0 { -half.y } else { half.y },
                    if i & 4 == 0 { -half.z } else { half.z },
                )
            })
            .collect();
        let t = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6], // -z, +z
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7], // -y, +y
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5], // -x, +x
        ];
        (v, t)
    }

    #[test]
    fn a_sampled_box_matches_the_analytic_one() {
        let half = Vec3::new(0.05, 0.03, 0.02);
        let (v, t) = box_mesh(half);
        let sdf = MeshSdf::new(&v, &t, 0.0025).unwrap();
        let exact = crate::Shape::Cuboid { half };
        for p in [
            Vec3::ZERO,
            Vec3::new(0.04, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 0.03),
            Vec3::new(0.06, 0.01, -0.01),
            Vec3::new(-0.049, 0.029, 0.0),
        ] {
            let (d, n) = sdf.query(p);
            let (e, en) = exact.query(p);
            assert!((d - e).abs() < 0.0025 * 0.5, "at {p}: {d} vs {e}");
            if e.abs() > 0.003 {
                assert!(n.dot(en) > 0.9, "at {p}: normal {n} vs {en}");
            }
        }
        // Far away, still positive and pointing away.
        let (d, n) = sdf.query(Vec3::new(0.5, 0.0, 0.0));
        assert!(d > 0.4 && n.x > 0.9, "{d} {n}");
    }

    /// The distance alone is the very number `query` gives, inside the grid and out of it,
    /// for the sampled mesh and for every analytic shape: rollouts that ask for it instead
    /// take the same steps to the same bits.
    #[test]
    fn a_distance_alone_is_bit_for_bit_the_querys() {
        let (v, t) = box_mesh(Vec3::new(0.05, 0.03, 0.02));
        let mesh = crate::Shape::Mesh(Arc::new(MeshSdf::new(&v, &t, 0.0025).unwrap()));
        let shapes = [
            mesh,
            crate::Shape::Plane,
            crate::Shape::Cuboid { half: Vec3::new(0.05, 0.03, 0.02) },
            crate::Shape::Sphere { radius: 0.04 },
            crate::Shape::Cylinder { radius: 0.03, half_height: 0.05 },
            crate::Shape::Capsule { radius: 0.02, half_height: 0.04 },
        ];
        // A lattice through the shapes, their surfaces and far outside the mesh's grid,
        // at steps that do not fall on its samples.
        let points: Vec<Vec3> = (0..13)
            .flat_map(|i| (0..13).flat_map(move |j| (0..13).map(move |k| (i, j, k))))
            .map(|(i, j, k)| (Vec3::new(i as f32, j as f32, k as f32) - 6.0) * 0.0137)
            .collect();
        for shape in &shapes {
            let mut inside = 0;
            for &p in &points {
                let (d, _) = shape.query(p);
                assert_eq!(shape.distance(p).to_bits(), d.to_bits(), "{shape:?} at {p}");
                inside += usize::from(d < 0.0);
            }
            assert!(inside > 0 && inside < points.len(), "{shape:?}: {inside} points inside");
        }
    }

    #[test]
    fn the_cache_returns_the_same_field_and_bad_meshes_are_refused() {
        let (v, t) = box_mesh(Vec3::splat(0.02));
        let a = MeshSdf::cached(&v, &t, 0.004).unwrap();
        let b = MeshSdf::cached(&v, &t, 0.004).unwrap();
        assert!(Arc::ptr_eq(&a, &b));
        let c = MeshSdf::cached(&v, &t, 0.005).unwrap();
        assert!(!Arc::ptr_eq(&a, &c));
        assert_eq!(MeshSdf::new(&v, &[], 0.01), Err(MeshSdfError::Empty));
        assert_eq!(
            MeshSdf::new(&v, &[[0, 1, 9]], 0.01),
            Err(MeshSdfError::BadIndex { index: 9, count: 8 })
        );
        assert_eq!(MeshSdf::new(&v, &t, 0.0), Err(MeshSdfError::BadSpacing(0.0)));
        assert!(matches!(MeshSdf::new(&v, &t, 1e-6), Err(MeshSdfError::TooLarge(_))));
    }
}
