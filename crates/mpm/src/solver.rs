//! The MLS-MPM solver: particles to grid (APIC with quadratic B-splines), grid update with
//! gravity and collider boundary conditions, grid to particles, deformation update.
//!
//! Every phase runs on the blocked grid of [`crate::grid`]: particles sorted by block,
//! scattered into per-block halos, gathered into the active grid blocks, and read back
//! through the same halos. Each parallel task owns what it writes and every sum is taken
//! in a fixed order, so a run gives the same bits on any number of threads.

use glam::{Mat3, Vec3, Vec4};
use rayon::prelude::*;

use crate::collider::Collider;
use crate::grid::{B, BLOCK, Blocks, H, HALO, OVERLAPS, in_block, in_halo};
use crate::material::{LANES, Material};

/// Which solver steps a particle set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Solver {
    /// The MLS-MPM grid of this module: dough, and the weakly compressible liquid.
    #[default]
    Mpm,
    /// The particle fluid of [`crate::sph`]: water.
    Sph,
}

/// Particles of one material, structure of arrays. The solver reorders them every substep
/// (sorted by grid block), so an index names a particle only between two substeps.
#[derive(Debug, Clone)]
pub struct ParticleSet {
    pub material: Material,
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    /// APIC affine velocity field.
    pub c: Vec<Mat3>,
    /// Deformation gradient of a solid; empty for a liquid, which keeps only `j`.
    pub f: Vec<Mat3>,
    /// Kirchhoff stress of a solid, computed with the deformation update; empty for a
    /// liquid.
    pub stress: Vec<Mat3>,
    /// Volume ratio of a liquid; empty for a solid (det F).
    pub j: Vec<f32>,
    /// Mass and initial volume of each particle.
    pub mass: f32,
    pub volume: f32,
    pub solver: Solver,
}

impl ParticleSet {
    /// Fill the box `lo..hi` with `per_cell^3` particles per grid cell of size `dx`, on a
    /// regular lattice (regular keeps tests exact).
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
        ParticleSet::at(material, x, spacing.powi(3))
    }

    /// Particles at rest at the points `x`, each standing for `volume` cubic metres.
    pub fn at(material: Material, x: Vec<Vec3>, volume: f32) -> ParticleSet {
        let count = x.len();
        let (solid, liquid) = if material.is_liquid() { (0, count) } else { (count, 0) };
        ParticleSet {
            material,
            x,
            v: vec![Vec3::ZERO; count],
            c: vec![Mat3::ZERO; count],
            f: vec![Mat3::IDENTITY; solid],
            stress: vec![Mat3::ZERO; solid],
            j: vec![1.0; liquid],
            mass: volume * material.density(),
            volume,
            solver: Solver::Mpm,
        }
    }

    /// Water for the particle fluid: one particle per point, each `spacing` apart and
    /// standing for a cube of that side.
    pub fn sph(x: Vec<Vec3>, spacing: f32) -> ParticleSet {
        let mut set = ParticleSet::at(Material::water(), x, spacing.powi(3));
        set.solver = Solver::Sph;
        set.c = Vec::new();
        set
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

    /// Bytes of particle state, per particle.
    pub fn bytes_per_particle(&self) -> usize {
        let per =
            |len: usize, size: usize| if self.is_empty() { 0 } else { len * size / self.len() };
        per(self.x.len(), size_of::<Vec3>())
            + per(self.v.len(), size_of::<Vec3>())
            + per(self.c.len(), size_of::<Mat3>())
            + per(self.f.len(), size_of::<Mat3>())
            + per(self.stress.len(), size_of::<Mat3>())
            + per(self.j.len(), size_of::<f32>())
    }

    /// Reorder every array by `order` (new index -> old index).
    fn permute(&mut self, order: &[u32], grain: usize) {
        fn gather<T: Copy + Send + Sync>(a: &mut Vec<T>, order: &[u32], grain: usize) {
            if !a.is_empty() {
                *a = order.par_iter().with_min_len(grain).map(|&i| a[i as usize]).collect();
            }
        }
        gather(&mut self.x, order, grain);
        gather(&mut self.v, order, grain);
        gather(&mut self.c, order, grain);
        gather(&mut self.f, order, grain);
        gather(&mut self.stress, order, grain);
        gather(&mut self.j, order, grain);
    }
}

/// The axis-aligned box the grid covers; particles must stay inside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    pub lo: Vec3,
    pub hi: Vec3,
    pub dx: f32,
}

impl Domain {
    /// Whether `p` lies in the box (its faces included).
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.lo).all() && p.cmple(self.hi).all()
    }
}

/// An MPM world: particle sets, colliders and the grid they meet on.
#[derive(Debug, Clone)]
pub struct MpmWorld {
    pub domain: Domain,
    pub sets: Vec<ParticleSet>,
    pub colliders: Vec<Collider>,
    pub gravity: Vec3,
    pub time: f64,
    /// Per collider, the linear and angular impulse (about the collider's frame origin)
    /// the material has given it since [`MpmWorld::take_impulses`] was last called.
    pub impulses: Vec<(Vec3, Vec3)>,
    /// The fewest items a parallel loop of this substep hands a thread: all of them (one
    /// thread) for a world too small to repay the threads' synchronisation.
    grain: usize,
    /// Nodes along each axis.
    dims: [usize; 3],
    blocks: Blocks,
    /// Per set, each particle's particle-block slot (its block id while sorting).
    slots: Vec<Vec<u32>>,
    /// Per set, where each particle block's particles start; one more entry than blocks.
    ranges: Vec<Vec<u32>>,
    /// Momentum (then velocity) and mass of the active grid blocks' nodes, BLOCK nodes a
    /// block, as (x, y, z, mass): one 4-lane vector a node, so a node's update is one
    /// vector operation, with the same per-lane arithmetic as three velocity components
    /// and a mass apart.
    grid: Vec<Vec4>,
    /// Per particle block, its halo: scattered momentum and mass, then gathered velocity
    /// and mass.
    halo: Vec<Vec4>,
    /// The particle fluid's working state.
    pub(crate) sph: crate::sph::Scratch,
}

/// Why the simulation cannot go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MpmError {
    #[error("a particle of set {set} became NaN or infinite")]
    NotFinite { set: usize },
    #[error("sets {mpm} (MPM) and {sph} (SPH) cannot share a world: one solver per world")]
    MixedSolvers { mpm: usize, sph: usize },
}

/// Cells of padding kept free at the domain's walls, where velocities into the wall are cut.
const WALL: usize = 3;
/// Worlds with fewer particles than this take their substeps on one thread: below it, waking
/// and joining the pool's threads (several times a substep) costs more than they save, and a
/// search already runs one rollout per thread.
pub const PARALLEL_FROM: usize = 8192;

impl MpmWorld {
    pub fn new(domain: Domain) -> MpmWorld {
        let n = ((domain.hi - domain.lo) / domain.dx).ceil();
        let dims = [n.x as usize + 1, n.y as usize + 1, n.z as usize + 1];
        MpmWorld {
            domain,
            sets: Vec::new(),
            colliders: Vec::new(),
            gravity: Vec3::new(0.0, 0.0, -9.81),
            time: 0.0,
            impulses: Vec::new(),
            grain: 1,
            dims,
            blocks: Blocks::new(dims),
            slots: Vec::new(),
            ranges: Vec::new(),
            grid: Vec::new(),
            halo: Vec::new(),
            sph: crate::sph::Scratch::default(),
        }
    }

    /// Bytes held per particle: particle state, the sort's slots, and the active grid,
    /// halos and block tables shared out.
    pub fn bytes_per_particle(&self) -> f64 {
        let particles: usize = self.sets.iter().map(|s| s.len()).sum();
        let state: usize = self.sets.iter().map(|s| s.bytes_per_particle() * s.len()).sum();
        let slots: usize = self.slots.iter().map(|s| s.capacity() * size_of::<u32>()).sum();
        let grid = (self.grid.capacity() + self.halo.capacity()) * size_of::<Vec4>()
            + self.blocks.table_bytes();
        (state + slots + grid + self.sph.bytes()) as f64 / particles.max(1) as f64
    }

    /// Grid blocks active in the last substep, and how many the domain has.
    pub fn active_blocks(&self) -> (usize, usize) {
        let c = self.blocks.counts;
        (self.blocks.grid_blocks.len(), c[0] * c[1] * c[2])
    }

    pub fn total_mass(&self) -> f64 {
        self.sets.iter().map(|s| f64::from(s.mass) * s.len() as f64).sum()
    }

    /// Kinetic energy and gravitational potential energy (zero at z = 0), joules.
    pub fn energy(&self) -> (f64, f64) {
        let mut kinetic = 0.0;
        let mut potential = 0.0;
        for s in &self.sets {
            let m = f64::from(s.mass);
            kinetic += s.v.iter().map(|v| 0.5 * m * f64::from(v.length_squared())).sum::<f64>();
            potential -= s.x.iter().map(|x| m * f64::from(self.gravity.dot(*x))).sum::<f64>();
        }
        (kinetic, potential)
    }

    /// The box holding every particle, `None` without particles.
    pub fn material_bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut all = self.sets.iter().flat_map(|s| s.x.iter().copied()).peekable();
        all.peek()?;
        Some(all.fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x))))
    }

    /// The fastest particle's speed, m/s.
    pub fn max_speed(&self) -> f32 {
        self.sets
            .iter()
            .flat_map(|s| s.v.iter())
            .map(|v| v.length_squared())
            .fold(0.0, f32::max)
            .sqrt()
    }

    /// Whether a moving collider's bounding ball comes within a few cells of the material's
    /// box, so the material must be stepped. `free(k)` says collider `k` belongs to a free
    /// body, which counts as moving even when still if it lies within those cells of the
    /// material itself: a box floating on water needs the water's push every step, while a
    /// long scoop lying still on the table beside a tank reaches the box of the water in it
    /// and kept the still water stepped for a whole rollout.
    pub fn disturbed(&self, free: &dyn Fn(usize) -> bool) -> bool {
        let Some((lo, hi)) = self.material_bounds() else { return false };
        let reach = 4.0 * self.domain.dx;
        let (lo, hi) = (lo - Vec3::splat(reach), hi + Vec3::splat(reach));
        self.colliders.iter().enumerate().any(|(k, c)| {
            let nearest = c.sdf.position.clamp(lo, hi);
            if (nearest - c.sdf.position).length() > c.sdf.shape.bound() {
                return false;
            }
            let moving = c.velocity.length() > 1e-4 || c.angular_velocity.length() > 1e-4;
            (moving || free(k))
                && self
                    .sets
                    .iter()
                    .flat_map(|s| s.x.iter())
                    .any(|&x| !c.sdf.surely_beyond(x, reach) && c.sdf.distance(x) <= reach)
        })
    }

    /// Stop every particle where it is (velocity and affine field to zero): still water
    /// or resting dough put to sleep.
    pub fn halt(&mut self) {
        for set in &mut self.sets {
            set.v.iter_mut().for_each(|v| *v = Vec3::ZERO);
            set.c.iter_mut().for_each(|c| *c = Mat3::ZERO);
        }
    }

    /// The largest stable substep: a wave crosses at most 0.3 cells, and so does the
    /// fastest particle.
    pub fn stable_dt(&self) -> f32 {
        let dx = self.domain.dx;
        let wave = self.sets.iter().map(|s| s.material.wave_speed()).fold(0.0, f32::max);
        let speed = self.max_speed();
        let by_wave = if wave > 0.0 { 0.3 * dx / wave } else { f32::INFINITY };
        let by_speed = if speed > 0.0 { 0.3 * dx / speed } else { f32::INFINITY };
        by_wave.min(by_speed).min(1e-3)
    }

    /// Advance `duration` seconds in stable substeps; colliders move on with their
    /// velocities between substeps. Returns the substeps taken.
    pub fn advance(&mut self, duration: f64) -> Result<usize, MpmError> {
        let of = |solver| self.sets.iter().position(|s| s.solver == solver);
        match (of(Solver::Mpm), of(Solver::Sph)) {
            (Some(mpm), Some(sph)) => return Err(MpmError::MixedSolvers { mpm, sph }),
            (None, Some(_)) => return self.advance_sph(duration),
            _ => {}
        }
        let end = self.time + duration;
        let mut substeps = 0;
        while self.time < end - 1e-12 {
            let dt = f64::from(self.stable_dt()).min(end - self.time) as f32;
            self.substep(dt)?;
            for c in &mut self.colliders {
                c.advance(dt);
            }
            substeps += 1;
        }
        Ok(substeps)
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
        let particles: usize = self.sets.iter().map(ParticleSet::len).sum();
        self.grain = if particles < PARALLEL_FROM { usize::MAX } else { 1 };
        self.check()?;
        self.sort();
        self.particles_to_halos(dt);
        self.halos_to_grid();
        self.update_grid(dt);
        self.grid_to_halos();
        self.halos_to_particles(dt);
        self.time += f64::from(dt);
        self.check()
    }

    /// Sort every set by particle block (stable counting sort) and activate the blocks.
    fn sort(&mut self) {
        let lo = self.domain.lo;
        let inv_dx = 1.0 / self.domain.dx;
        self.slots.resize(self.sets.len(), Vec::new());
        self.ranges.resize(self.sets.len(), Vec::new());
        let (blocks, grain) = (&self.blocks, self.grain);
        for (set, slots) in self.sets.iter().zip(&mut self.slots) {
            slots.clear();
            set.x
                .par_iter()
                .with_min_len(grain)
                .map(|x| {
                    let base = ((*x - lo) * inv_dx - 0.5).as_uvec3();
                    let b = [base.x as usize / B, base.y as usize / B, base.z as usize / B];
                    blocks.id(b)
                })
                .collect_into_vec(slots);
        }
        self.blocks.activate(self.slots.iter().map(|s| &s[..]));
        let count = self.blocks.particle_blocks.len();
        for ((set, slots), ranges) in
            self.sets.iter_mut().zip(&mut self.slots).zip(&mut self.ranges)
        {
            let blocks = &self.blocks;
            slots.par_iter_mut().with_min_len(grain).for_each(|s| {
                *s = blocks.particle_slot(*s).unwrap_or_default() as u32;
            });
            ranges.clear();
            ranges.resize(count + 1, 0);
            for &s in slots.iter() {
                ranges[s as usize + 1] += 1;
            }
            for k in 0..count {
                ranges[k + 1] += ranges[k];
            }
            if slots.is_sorted() {
                continue;
            }
            let mut next = ranges.clone();
            let mut order = vec![0u32; slots.len()];
            for (p, &s) in slots.iter().enumerate() {
                order[next[s as usize] as usize] = p as u32;
                next[s as usize] += 1;
            }
            set.permute(&order, grain);
            let sorted: Vec<u32> = order.iter().map(|&p| slots[p as usize]).collect();
            *slots = sorted;
        }
    }

    /// Particles to grid, first step: each particle block scatters its particles' mass
    /// and momentum into its own halo.
    fn particles_to_halos(&mut self, dt: f32) {
        let count = self.blocks.particle_blocks.len();
        self.halo.clear();
        self.halo.resize(count * HALO, Vec4::ZERO);
        let dx = self.domain.dx;
        let inv_dx = 1.0 / dx;
        let lo = self.domain.lo;
        let (sets, ranges, blocks) = (&self.sets, &self.ranges, &self.blocks);
        self.halo.par_chunks_mut(HALO).enumerate().with_min_len(self.grain).for_each(
            |(slot, halo)| {
                let origin = blocks.coords(blocks.particle_blocks[slot]).map(|c| c * B);
                for (set, range) in sets.iter().zip(ranges) {
                    let (start, end) = (range[slot] as usize, range[slot + 1] as usize);
                    scatter(set, start..end, origin, lo, dx, inv_dx, dt, halo);
                }
            },
        );
    }

    /// Particles to grid, second step: each grid block adds up the halos overlapping it,
    /// always in the order of [`OVERLAPS`].
    fn halos_to_grid(&mut self) {
        let count = self.blocks.grid_blocks.len();
        self.grid.clear();
        self.grid.resize(count * BLOCK, Vec4::ZERO);
        let (blocks, halo) = (&self.blocks, &self.halo);
        self.grid.par_chunks_mut(BLOCK).enumerate().with_min_len(self.grain).for_each(
            |(slot, grid)| {
                let g = blocks.coords(blocks.grid_blocks[slot]);
                for d in OVERLAPS {
                    if (0..3).any(|a| g[a] < d[a]) {
                        continue;
                    }
                    let source = blocks.id([g[0] - d[0], g[1] - d[1], g[2] - d[2]]);
                    let Some(p) = blocks.particle_slot(source) else { continue };
                    let halo = &halo[p * HALO..][..HALO];
                    overlap(d, |h, n| grid[n] += halo[h]);
                }
            },
        );
    }

    /// Grid update: momentum to velocity, gravity, colliders, domain walls. What a
    /// collider's boundary condition takes from the material is its impulse, summed over
    /// blocks in block order.
    fn update_grid(&mut self, dt: f32) {
        let (dx, lo, dims, gravity) = (self.domain.dx, self.domain.lo, self.dims, self.gravity);
        let (blocks, colliders) = (&self.blocks, &self.colliders);
        // Thin walls hold liquids still (see `Collider::project_velocity`). Dough is not
        // given the rule: it does not flow into a wall, and holding its nodes to a light
        // tool's velocity makes the explicit coupling overshoot (a 50 g plate dropped on
        // dough bounced off it).
        let hold_thin = self.sets.iter().any(|s| s.material.is_liquid());
        let per_block: Vec<Vec<(Vec3, Vec3)>> = self
            .grid
            .par_chunks_mut(BLOCK)
            .enumerate()
            .with_min_len(self.grain)
            .map(|(slot, grid)| {
                let origin = blocks.coords(blocks.grid_blocks[slot]).map(|c| c * B);
                // Colliders that reach this block: its nodes lie within 2.6 cells of its
                // centre, and a sampled distance may be a cell short.
                let centre = lo
                    + (Vec3::new(origin[0] as f32, origin[1] as f32, origin[2] as f32) + 1.5) * dx;
                let near: Vec<usize> = (0..colliders.len())
                    .filter(|&c| colliders[c].sdf.distance(centre) < 3.6 * dx)
                    .collect();
                let mut impulses = vec![
                    (Vec3::ZERO, Vec3::ZERO);
                    if near.is_empty() { 0 } else { colliders.len() }
                ];
                for (l, g) in grid.iter_mut().enumerate() {
                    let m = g.w;
                    if m <= 0.0 {
                        continue;
                    }
                    let node =
                        [origin[0] + l % B, origin[1] + (l / B) % B, origin[2] + l / (B * B)];
                    let mut v = g.truncate() / m + gravity * dt;
                    let pos = lo + Vec3::new(node[0] as f32, node[1] as f32, node[2] as f32) * dx;
                    for &c in &near {
                        let collider = &colliders[c];
                        let before = v;
                        v = collider.project_velocity(pos, v, hold_thin);
                        if v != before {
                            let impulse = (before - v) * m;
                            let (linear, angular) = &mut impulses[c];
                            *linear += impulse;
                            *angular += (pos - collider.sdf.centre()).cross(impulse);
                        }
                    }
                    for a in 0..3 {
                        let low = node[a] < WALL && v[a] < 0.0;
                        let high = node[a] + WALL >= dims[a] && v[a] > 0.0;
                        if low || high {
                            v[a] = 0.0;
                        }
                    }
                    *g = v.extend(m);
                }
                impulses
            })
            .collect();
        for block in per_block {
            for (total, (linear, angular)) in self.impulses.iter_mut().zip(block) {
                total.0 += linear;
                total.1 += angular;
            }
        }
    }

    /// Grid to particles, first step: each particle block copies the grid velocities (and
    /// masses) its particles read into its halo.
    fn grid_to_halos(&mut self) {
        let (blocks, grid) = (&self.blocks, &self.grid);
        self.halo.par_chunks_mut(HALO).enumerate().with_min_len(self.grain).for_each(
            |(slot, halo)| {
                let b = blocks.coords(blocks.particle_blocks[slot]);
                for d in OVERLAPS {
                    let g = [b[0] + d[0], b[1] + d[1], b[2] + d[2]];
                    if (0..3).any(|a| g[a] >= blocks.counts[a]) {
                        continue;
                    }
                    let Some(s) = blocks.grid_slot(blocks.id(g)) else { continue };
                    let grid = &grid[s * BLOCK..][..BLOCK];
                    overlap(d, |h, n| halo[h] = grid[n]);
                }
            },
        );
    }

    /// Grid to particles, second step: each particle reads its block's halo and writes
    /// only itself: velocity, affine field, position, deformation.
    fn halos_to_particles(&mut self, dt: f32) {
        let dx = self.domain.dx;
        let inv_dx = 1.0 / dx;
        let lo = self.domain.lo;
        // Per particle block, the colliders its particles may end up in (a bit each): its
        // particles lie within 3.5 cells of the block's centre and move at most 0.3 cells.
        let (blocks, colliders) = (&self.blocks, &self.colliders);
        let near: Vec<u64> = blocks
            .particle_blocks
            .par_iter()
            .with_min_len(self.grain)
            .map(|&id| {
                let o = blocks.coords(id).map(|c| c * B);
                let centre = lo + (Vec3::new(o[0] as f32, o[1] as f32, o[2] as f32) + 2.5) * dx;
                colliders.iter().enumerate().fold(0u64, |mask, (c, collider)| {
                    let reach = c >= 63 || collider.sdf.distance(centre) < 4.8 * dx;
                    if reach { mask | 1u64 << c.min(63) } else { mask }
                })
            })
            .collect();
        let (near, halo, grain) = (&near, &self.halo, self.grain);
        let inside = self.inside();
        for (set, slots) in self.sets.iter_mut().zip(&self.slots) {
            let material = set.material;
            // A particle's halo offset and stencil weights.
            let stencil_at = |slot: u32, x: Vec3| {
                let origin = blocks.coords(blocks.particle_blocks[slot as usize]).map(|c| c * B);
                (slot as usize * HALO, stencil(x, origin, lo, dx, inv_dx))
            };
            // A cell's mass at the material's rest density, over which a liquid particle's
            // share of the grid's mass gives the volume it has: where particles crowd
            // (stopped at a wall by `advect` while their velocity field still flows into
            // it) this falls below the J that the velocity's divergence tracks.
            let rest_cell_mass = set.mass / set.volume * dx * dx * dx;
            // Move a particle on with its velocity, stopped where it meets a collider and slid
            // along it: the grid's boundary condition alone lets material through a wall
            // thinner than a cell, which no node lies in. The domain's walls hold what
            // reaches them. (Taking the velocity into the wall away here too lets water
            // through a turning cup's wall: the grid's condition is the one to keep.)
            let advect = |slot: u32, x: Vec3, v: Vec3| {
                let mut to = x + v * dt;
                let mut mask = near[slot as usize];
                while mask != 0 {
                    let c = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    // The last bit stands for every collider from 63 on.
                    let upto = if c == 63 { colliders.len() } else { c + 1 };
                    for collider in &colliders[c..upto] {
                        if let Some(end) = collider.clip_path(x, to) {
                            to = end;
                        }
                    }
                }
                to.clamp(inside.0, inside.1)
            };
            if material.is_liquid() {
                (&mut set.x, &mut set.v, &mut set.c, &mut set.j, slots)
                    .into_par_iter()
                    .with_min_len(grain)
                    .for_each(|(x, v, c, j, &slot)| {
                        let (h, st) = stencil_at(slot, *x);
                        let (vel, aff) = gather(&halo[h..][..HALO], &st, inv_dx);
                        *j *= 1.0 + dt * (aff.x_axis.x + aff.y_axis.y + aff.z_axis.z);
                        // Crowding the divergence missed is compression all the same: without
                        // this, water pressed onto a cup's floor packed into a sheet at J = 1.
                        let m = gather_mass(&halo[h..][..HALO], &st);
                        *j = j.min(rest_cell_mass / m.max(f32::MIN_POSITIVE));
                        *x = advect(slot, *x, vel);
                        *v = vel;
                        *c = aff;
                    });
            } else {
                // In runs of LANES particles, whose SVDs are taken together.
                (
                    set.x.par_chunks_mut(LANES),
                    set.v.par_chunks_mut(LANES),
                    set.c.par_chunks_mut(LANES),
                    set.f.par_chunks_mut(LANES),
                    set.stress.par_chunks_mut(LANES),
                    slots.par_chunks(LANES),
                )
                    .into_par_iter()
                    .with_min_len(grain)
                    .for_each(|(x, v, c, f, stress, slots)| {
                        let mut trial = [Mat3::IDENTITY; LANES];
                        for i in 0..x.len() {
                            let (h, st) = stencil_at(slots[i], x[i]);
                            let (vel, aff) = gather(&halo[h..][..HALO], &st, inv_dx);
                            trial[i] = (Mat3::IDENTITY + aff * dt) * f[i];
                            x[i] = advect(slots[i], x[i], vel);
                            v[i] = vel;
                            c[i] = aff;
                        }
                        let updated = material.update_lanes(&trial);
                        for i in 0..x.len() {
                            (f[i], stress[i]) = updated[i];
                        }
                    });
            }
        }
    }

    /// The box particles are kept in: the domain less a cell on each side.
    fn inside(&self) -> (Vec3, Vec3) {
        let margin = Vec3::splat(self.domain.dx);
        (self.domain.lo + margin, self.domain.hi - margin)
    }

    /// NaN or infinity anywhere. Velocities are checked as well as positions: a position
    /// moved by a NaN velocity is clamped into the domain box, which would hide it.
    fn check(&self) -> Result<(), MpmError> {
        for (s, set) in self.sets.iter().enumerate() {
            if !set.x.iter().all(|x| x.is_finite()) || !set.v.iter().all(|v| v.is_finite()) {
                return Err(MpmError::NotFinite { set: s });
            }
        }
        Ok(())
    }
}

/// Visit the nodes a particle block's halo shares with the grid block `d` (0 or 1 per
/// axis) above it, as (index in the halo, index in the grid block), in a fixed order.
#[inline]
fn overlap(d: [usize; 3], mut visit: impl FnMut(usize, usize)) {
    let reach = d.map(|d| if d == 1 { H - B } else { B });
    for lz in 0..reach[2] {
        for ly in 0..reach[1] {
            for lx in 0..reach[0] {
                visit(
                    in_halo([lx + B * d[0], ly + B * d[1], lz + B * d[2]]),
                    in_block([lx, ly, lz]),
                );
            }
        }
    }
}

/// A particle's lowest stencil node in its block's halo, weights and node offsets.
type Stencil = ([usize; 3], [Vec3; 3], [Vec3; 3]);

/// The stencil of a particle at world point `x`: its lowest node relative to the block
/// origin `origin` (0..B per axis), the B-spline weights along each axis, and the node
/// offsets from the particle, `(node - x)` in metres, along each axis.
#[inline]
fn stencil(x: Vec3, origin: [usize; 3], lo: Vec3, dx: f32, inv_dx: f32) -> Stencil {
    let xp = (x - lo) * inv_dx;
    // Truncation is the floor here: particles stay at least a cell inside the domain.
    let base = (xp - 0.5).as_uvec3().as_vec3();
    let f = xp - base;
    let w = [
        (Vec3::splat(1.5) - f) * (Vec3::splat(1.5) - f) * 0.5,
        Vec3::splat(0.75) - (f - 1.0) * (f - 1.0),
        (f - 0.5) * (f - 0.5) * 0.5,
    ];
    let d = [-f * dx, (Vec3::ONE - f) * dx, (Vec3::splat(2.0) - f) * dx];
    let local =
        [base.x as usize - origin[0], base.y as usize - origin[1], base.z as usize - origin[2]];
    (local, w, d)
}

/// Scatter the particles `range` of `set` into a halo of (momentum, mass) nodes.
#[allow(clippy::too_many_arguments)]
fn scatter(
    set: &ParticleSet,
    range: std::ops::Range<usize>,
    origin: [usize; 3],
    lo: Vec3,
    dx: f32,
    inv_dx: f32,
    dt: f32,
    halo: &mut [Vec4],
) {
    let material = set.material;
    let mass = set.mass;
    let scale = -dt * set.volume * 4.0 * inv_dx * inv_dx;
    let bulk = material.lame().1;
    for p in range {
        let (l, w, d) = stencil(set.x[p], origin, lo, dx, inv_dx);
        let stress = if material.is_liquid() {
            let j = set.j[p];
            Mat3::from_diagonal(Vec3::splat(bulk * (j - 1.0) * j))
        } else {
            set.stress[p]
        };
        let affine = stress * scale + set.c[p] * mass;
        // The affine columns carry no mass; the momentum's fourth lane is the mass, so a
        // node's share is one vector times its weight.
        let (ax, ay, az) =
            (affine.x_axis.extend(0.0), affine.y_axis.extend(0.0), affine.z_axis.extend(0.0));
        let momentum = (set.v[p] * mass).extend(mass);
        for c in 0..3 {
            let wz = w[c].z;
            let tz = momentum + az * d[c].z;
            for b in 0..3 {
                let wyz = w[b].y * wz;
                let tyz = tz + ay * d[b].y;
                let row = &mut halo[in_halo([l[0], l[1] + b, l[2] + c])..][..3];
                for (a, node) in row.iter_mut().enumerate() {
                    *node += (tyz + ax * d[a].x) * (w[a].x * wyz);
                }
            }
        }
    }
}

/// The grid mass at `x`, weighted as the particle's own share of it would be.
#[inline]
fn gather_mass(halo: &[Vec4], (l, w, _): &Stencil) -> f32 {
    let mut m = 0.0;
    for c in 0..3 {
        for b in 0..3 {
            let row = &halo[in_halo([l[0], l[1] + b, l[2] + c])..][..3];
            let along: f32 = (0..3).map(|a| row[a].w * w[a].x).sum();
            m += along * w[b].y * w[c].z;
        }
    }
    m
}

/// Velocity and APIC affine field of a particle with stencil `(l, w, d)`, read from its
/// block's halo.
#[inline]
fn gather(halo: &[Vec4], (l, w, d): &Stencil, inv_dx: f32) -> (Vec3, Mat3) {
    let mut v = Vec4::ZERO;
    let (mut bx, mut by, mut bz) = (Vec4::ZERO, Vec4::ZERO, Vec4::ZERO);
    for c in 0..3 {
        for b in 0..3 {
            let wyz = w[b].y * w[c].z;
            let row = &halo[in_halo([l[0], l[1] + b, l[2] + c])..][..3];
            let mut sum = Vec4::ZERO;
            let mut sum_x = Vec4::ZERO;
            for a in 0..3 {
                let g = row[a] * w[a].x;
                sum += g;
                sum_x += g * d[a].x;
            }
            sum *= wyz;
            v += sum;
            bx += sum_x * wyz;
            by += sum * d[b].y;
            bz += sum * d[c].z;
        }
    }
    let scale = 4.0 * inv_dx * inv_dx;
    let col = |b: Vec4| b.truncate() * scale;
    (v.truncate(), Mat3::from_cols(col(bx), col(by), col(bz)))
}
