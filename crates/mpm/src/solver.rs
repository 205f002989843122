//! The MLS-MPM solver: particles to grid (APIC with quadratic B-splines), grid update with
//! gravity and collider boundary conditions, grid to particles, deformation update.
//!
//! This first version is the serial reference: one dense grid over the domain, particles
//! in the order they were added, so every run is bit-identical. The blocked, coloured,
//! parallel layout of the MPM issue builds on it and must agree with it.

use glam::{Mat3, Vec3};
use rayon::prelude::*;

use crate::collider::Collider;
use crate::material::Material;

/// Particles of one material, structure of arrays.
#[derive(Debug, Clone)]
pub struct ParticleSet {
    pub material: Material,
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    /// APIC affine velocity field.
    pub c: Vec<Mat3>,
    /// Deformation gradient (solids); for a liquid only its determinant is kept, in `j`.
    pub f: Vec<Mat3>,
    /// Kirchhoff stress of the solids, computed with the deformation update.
    pub stress: Vec<Mat3>,
    pub j: Vec<f32>,
    /// Mass and initial volume of each particle.
    pub mass: f32,
    pub volume: f32,
}

impl ParticleSet {
    /// Fill the box `lo..hi` with `per_cell^3` particles per grid cell of size `dx`, on a
    /// regular lattice (jittered lattices are for later; regular keeps tests exact).
    pub fn block(material: Material, lo: Vec3, hi: Vec3, dx: f32, per_cell: usize) -> ParticleSet {
        let spacing = dx / per_cell as f32;
        let n = ((hi - lo) / spacing).round().max(Vec3::ONE);
        let (nx, ny, nz) = (n.x as usize, n.y as usize, n.z as usize);
        let mut x = Vec::with_capacity(nx * ny * nz);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    x.push(lo + (Vec3::new(i as f32, j as f32, k as f32) + 0.5) * spacing);
                }
            }
        }
        let volume = spacing.powi(3);
        let count = x.len();
        ParticleSet {
            material,
            x,
            v: vec![Vec3::ZERO; count],
            c: vec![Mat3::ZERO; count],
            f: vec![Mat3::IDENTITY; if material.is_liquid() { 0 } else { count }],
            stress: vec![Mat3::ZERO; if material.is_liquid() { 0 } else { count }],
            j: vec![1.0; count],
            mass: volume * material.density(),
            volume,
        }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Current volume: the initial volume times the volume ratio, summed.
    pub fn current_volume(&self) -> f64 {
        if self.material.is_liquid() {
            self.j.iter().map(|&j| f64::from(self.volume * j)).sum()
        } else {
            self.f.iter().map(|f| f64::from(self.volume * f.determinant())).sum()
        }
    }
}

/// The axis-aligned box the grid covers; particles must stay inside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    pub lo: Vec3,
    pub hi: Vec3,
    pub dx: f32,
}

/// An MPM world: particle sets, colliders and the grid they meet on.
#[derive(Debug, Clone)]
pub struct MpmWorld {
    pub domain: Domain,
    pub sets: Vec<ParticleSet>,
    pub colliders: Vec<Collider>,
    pub gravity: Vec3,
    pub time: f64,
    /// Per collider, the linear and angular impulse (about the collider's centre) the
    /// material has given it since [`MpmWorld::take_impulses`] was last called.
    pub impulses: Vec<(Vec3, Vec3)>,
    dims: [usize; 3],
    grid_m: Vec<f32>,
    grid_v: Vec<Vec3>,
}

/// Why the simulation cannot go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MpmError {
    #[error("a particle of set {set} became NaN or infinite")]
    NotFinite { set: usize },
    #[error("a particle of set {set} left the domain")]
    LeftDomain { set: usize },
}

/// Cells of padding kept free at the domain's walls, where velocities into the wall are cut.
const WALL: usize = 3;
/// Z slabs of the parallel particle-to-grid transfer: a fixed number, whatever the threads.
const SLABS: usize = 8;

impl MpmWorld {
    pub fn new(domain: Domain) -> MpmWorld {
        let n = ((domain.hi - domain.lo) / domain.dx).ceil();
        let dims = [n.x as usize + 1, n.y as usize + 1, n.z as usize + 1];
        let len = dims[0] * dims[1] * dims[2];
        MpmWorld {
            domain,
            sets: Vec::new(),
            colliders: Vec::new(),
            gravity: Vec3::new(0.0, 0.0, -9.81),
            time: 0.0,
            impulses: Vec::new(),
            dims,
            grid_m: vec![0.0; len],
            grid_v: vec![Vec3::ZERO; len],
        }
    }

    /// Bytes held per particle: particle state plus the grid, shared out.
    pub fn bytes_per_particle(&self) -> f64 {
        let particles: usize = self.sets.iter().map(|s| s.len()).sum();
        let state: usize = self
            .sets
            .iter()
            .map(|s| {
                s.x.len() * size_of::<Vec3>() * 2
                    + s.c.len() * size_of::<Mat3>()
                    + s.f.len() * size_of::<Mat3>() * 2
                    + s.j.len() * size_of::<f32>()
            })
            .sum();
        let grid = self.grid_m.len() * size_of::<f32>() + self.grid_v.len() * size_of::<Vec3>();
        (state + grid) as f64 / particles.max(1) as f64
    }

    pub fn total_mass(&self) -> f64 {
        self.sets.iter().map(|s| f64::from(s.mass) * s.len() as f64).sum()
    }

    /// The largest stable substep: a wave crosses at most 0.3 cells, and so does the
    /// fastest particle.
    pub fn stable_dt(&self) -> f32 {
        let dx = self.domain.dx;
        let wave = self.sets.iter().map(|s| s.material.wave_speed()).fold(0.0, f32::max);
        let speed =
            self.sets.iter().flat_map(|s| s.v.iter().map(|v| v.length())).fold(0.0, f32::max);
        let by_wave = if wave > 0.0 { 0.3 * dx / wave } else { f32::INFINITY };
        let by_speed = if speed > 0.0 { 0.3 * dx / speed } else { f32::INFINITY };
        by_wave.min(by_speed).min(1e-3)
    }

    /// Advance `duration` seconds in stable substeps.
    pub fn advance(&mut self, duration: f64) -> Result<usize, MpmError> {
        let end = self.time + duration;
        let mut substeps = 0;
        while self.time < end - 1e-12 {
            let dt = f64::from(self.stable_dt()).min(end - self.time) as f32;
            self.substep(dt)?;
            // Colliders move on between substeps (by their centre's velocity).
            for c in &mut self.colliders {
                c.sdf = c.sdf.translated(c.velocity * dt);
            }
            substeps += 1;
        }
        Ok(substeps)
    }

    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// The impulses given to each collider since the last call, and a reset.
    pub fn take_impulses(&mut self) -> Vec<(Vec3, Vec3)> {
        let n = self.colliders.len();
        let mut out = std::mem::take(&mut self.impulses);
        out.resize(n, (Vec3::ZERO, Vec3::ZERO));
        self.impulses = vec![(Vec3::ZERO, Vec3::ZERO); n];
        out
    }

    /// One MLS-MPM substep of `dt` seconds.
    pub fn substep(&mut self, dt: f32) -> Result<(), MpmError> {
        self.impulses.resize(self.colliders.len(), (Vec3::ZERO, Vec3::ZERO));
        let dx = self.domain.dx;
        let inv_dx = 1.0 / dx;
        let lo = self.domain.lo;
        self.grid_m.iter_mut().for_each(|m| *m = 0.0);
        self.grid_v.iter_mut().for_each(|v| *v = Vec3::ZERO);

        // Particles to grid, in slabs of Z layers: each slab gathers its particles'
        // contributions into a private buffer (its layers plus the 2 the stencil spills
        // into), in parallel; the buffers are then added into the grid in slab order. The
        // partition does not depend on the thread count, so neither do the sums.
        let plane = self.dims[0] * self.dims[1];
        let slab_layers = self.dims[2].div_ceil(SLABS).max(1);
        let mut members: Vec<Vec<(usize, usize)>> = vec![Vec::new(); SLABS];
        for (s, set) in self.sets.iter().enumerate() {
            for (p, x) in set.x.iter().enumerate() {
                let base_z = (((x.z - lo.z) * inv_dx - 0.5).floor().max(0.0)) as usize;
                members[(base_z / slab_layers).min(SLABS - 1)].push((s, p));
            }
        }
        let sets = &self.sets;
        let dims = self.dims;
        let buffers: Vec<(usize, Vec<f32>, Vec<Vec3>)> = members
            .par_iter()
            .enumerate()
            .map(|(slab, list)| {
                let z0 = slab * slab_layers;
                let layers = (slab_layers + 2).min(dims[2].saturating_sub(z0));
                let mut m = vec![0.0f32; plane * layers];
                let mut mv = vec![Vec3::ZERO; plane * layers];
                for &(s, p) in list {
                    let set = &sets[s];
                    let (mass, volume, material) = (set.mass, set.volume, set.material);
                    let xp = (set.x[p] - lo) * inv_dx;
                    let (base, w) = weights(xp);
                    let stress = if material.is_liquid() {
                        let (_, k) = material.lame();
                        let j = set.j[p];
                        Mat3::IDENTITY * (k * (j - 1.0) * j)
                    } else {
                        set.stress[p]
                    };
                    let affine = stress * (-dt * volume * 4.0 * inv_dx * inv_dx) + set.c[p] * mass;
                    let momentum = set.v[p] * mass;
                    for c in 0..3 {
                        let z = base.z as usize + c - z0;
                        for b in 0..3 {
                            for a in 0..3 {
                                let weight = w[a].x * w[b].y * w[c].z;
                                let offset = Vec3::new(a as f32, b as f32, c as f32);
                                let dpos = (offset - (xp - base)) * dx;
                                let node = base.x as usize
                                    + a
                                    + dims[0] * (base.y as usize + b + dims[1] * z);
                                mv[node] += (momentum + affine * dpos) * weight;
                                m[node] += mass * weight;
                            }
                        }
                    }
                }
                (z0, m, mv)
            })
            .collect();
        for (z0, m, mv) in buffers {
            let at = z0 * plane;
            for (i, (dm, dv)) in m.iter().zip(&mv).enumerate() {
                self.grid_m[at + i] += dm;
                self.grid_v[at + i] += *dv;
            }
        }

        // Grid update: momentum to velocity, gravity, colliders, domain walls.
        for k in 0..self.dims[2] {
            for j in 0..self.dims[1] {
                for i in 0..self.dims[0] {
                    let node = self.index(i, j, k);
                    let m = self.grid_m[node];
                    if m <= 0.0 {
                        continue;
                    }
                    let mut v = self.grid_v[node] / m + self.gravity * dt;
                    let pos = lo + Vec3::new(i as f32, j as f32, k as f32) * dx;
                    for (c, collider) in self.colliders.iter().enumerate() {
                        let before = v;
                        v = collider.project_velocity(pos, v);
                        if v != before {
                            // What the boundary took from the material, the collider received.
                            let impulse = (before - v) * m;
                            let (linear, angular) = &mut self.impulses[c];
                            *linear += impulse;
                            *angular += (pos - collider.sdf.centre()).cross(impulse);
                        }
                    }
                    let near_low = [i < WALL, j < WALL, k < WALL];
                    let near_high = [
                        i + WALL >= self.dims[0],
                        j + WALL >= self.dims[1],
                        k + WALL >= self.dims[2],
                    ];
                    for a in 0..3 {
                        if (near_low[a] && v[a] < 0.0) || (near_high[a] && v[a] > 0.0) {
                            v[a] = 0.0;
                        }
                    }
                    self.grid_v[node] = v;
                }
            }
        }

        // Grid to particles: each particle reads the grid and writes only itself.
        let grid_v = &self.grid_v;
        let colliders = &self.colliders;
        let node = |i: usize, j: usize, k: usize| i + dims[0] * (j + dims[1] * k);
        for set in &mut self.sets {
            let material = set.material;
            let updated: Vec<(Vec3, Mat3, Vec3, Mat3, Mat3, f32)> = (0..set.len())
                .into_par_iter()
                .map(|p| {
                    let xp = (set.x[p] - lo) * inv_dx;
                    let (base, w) = weights(xp);
                    let mut v = Vec3::ZERO;
                    let mut b_mat = Mat3::ZERO;
                    for c in 0..3 {
                        for b in 0..3 {
                            for a in 0..3 {
                                let weight = w[a].x * w[b].y * w[c].z;
                                let offset = Vec3::new(a as f32, b as f32, c as f32);
                                let dpos = (offset - (xp - base)) * dx;
                                let gv = grid_v[node(
                                    base.x as usize + a,
                                    base.y as usize + b,
                                    base.z as usize + c,
                                )];
                                v += gv * weight;
                                b_mat += outer(gv, dpos) * weight;
                            }
                        }
                    }
                    let c = b_mat * (4.0 * inv_dx * inv_dx);
                    let mut x = set.x[p] + v * dt;
                    // Keep particles out of colliders (thin walls would let them through).
                    for collider in colliders {
                        x = collider.project_point(x);
                    }
                    if material.is_liquid() {
                        let j = set.j[p] * (1.0 + dt * (c.x_axis.x + c.y_axis.y + c.z_axis.z));
                        (v, c, x, Mat3::ZERO, Mat3::ZERO, j)
                    } else {
                        let (f, stress) = material.update((Mat3::IDENTITY + c * dt) * set.f[p]);
                        (v, c, x, f, stress, f.determinant())
                    }
                })
                .collect();
            for (p, (v, c, x, f, stress, j)) in updated.into_iter().enumerate() {
                set.v[p] = v;
                set.c[p] = c;
                set.x[p] = x;
                set.j[p] = j;
                if !material.is_liquid() {
                    set.f[p] = f;
                    set.stress[p] = stress;
                }
            }
        }
        self.time += f64::from(dt);
        self.check()
    }

    fn check(&self) -> Result<(), MpmError> {
        let (lo, hi) = (
            self.domain.lo + Vec3::splat(self.domain.dx),
            self.domain.hi - Vec3::splat(self.domain.dx),
        );
        for (s, set) in self.sets.iter().enumerate() {
            for x in &set.x {
                if !x.is_finite() {
                    return Err(MpmError::NotFinite { set: s });
                }
                if x.cmplt(lo).any() || x.cmpgt(hi).any() {
                    return Err(MpmError::LeftDomain { set: s });
                }
            }
        }
        Ok(())
    }
}

/// The lowest of the 3 x 3 x 3 nodes a particle at grid coordinate `xp` touches, and the
/// quadratic B-spline weights along each axis.
fn weights(xp: Vec3) -> (Vec3, [Vec3; 3]) {
    let base = (xp - 0.5).floor();
    let fx = xp - base;
    let w = [
        (Vec3::splat(1.5) - fx) * (Vec3::splat(1.5) - fx) * 0.5,
        Vec3::splat(0.75) - (fx - 1.0) * (fx - 1.0),
        (fx - 0.5) * (fx - 0.5) * 0.5,
    ];
    (base, w)
}

fn outer(a: Vec3, b: Vec3) -> Mat3 {
    Mat3::from_cols(a * b.x, a * b.y, a * b.z)
}
