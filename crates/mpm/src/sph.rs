//! Water as a particle fluid: position-based fluids (Macklin and Müller 2013), a form of
//! SPH whose incompressibility is a density constraint solved by Jacobi iterations, so
//! that it stays stable at millisecond steps where a weakly compressible SPH needs tenths
//! of one. It needs no grid over the empty air, and a funnel's bore a few particles wide
//! passes water. Sets whose [`Solver`] is `Sph` step here, meeting the same [`Collider`]s
//! as the MPM (walls keep particles a radius away; the push goes back to the collider as
//! an impulse). A particle that leaves the domain is lost water: it stays where it left,
//! still, and is not stepped again.
//!
//! Each neighbour pair is visited once, adding to both particles' sums, in a fixed order
//! (the particles sorted by cell) on one thread, so a run gives the same bits every time
//! and whatever the thread pool's size.

use glam::Vec3;

use crate::solver::{MpmError, MpmWorld, Solver};

/// The kernel radius in particle spacings.
pub const SUPPORT: f32 = 2.0;
/// Jacobi iterations of the density constraint a substep.
pub const ITERATIONS: usize = 4;
/// The substep, s. It is fixed: the velocities are the position corrections over the
/// substep, so a substep that shrank as the particles sped up (a CFL rule) would make the
/// next correction's velocity larger still, and an impact ran away to 300 km/s.
pub const SUBSTEP: f32 = 2e-3;
/// XSPH viscosity: the share of the neighbours' mean relative velocity a particle takes on
/// each substep.
pub const VISCOSITY: f32 = 0.01;
/// Constraint relaxation, as a share of a particle's constraint gradient in the lattice.
const RELAXATION: f32 = 0.05;

/// The solver's working state: particles gathered from the sets, their neighbour lists and
/// the lattice's kernel sums. Rebuilt on every advance; kept to reuse the allocations.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    x: Vec<Vec3>,
    v: Vec<Vec3>,
    p: Vec<Vec3>,
    /// (set, index) each gathered particle came from.
    origin: Vec<(u32, u32)>,
    /// Particles lost in this advance, and where they came from.
    lost: Vec<Vec3>,
    lost_origin: Vec<(u32, u32)>,
    /// Each particle's cell, ascending once sorted, and the sort's (cell, index) pairs.
    cell_of: Vec<u32>,
    keyed: Vec<(u32, u32)>,
    /// Where each cell's run of `cell_of` starts (one more entry than cells); empty when
    /// the particles are spread too thin for a table.
    cell_start: Vec<u32>,
    spare: Vec<Vec3>,
    spare_origin: Vec<(u32, u32)>,
    neighbours: Vec<u32>,
    neighbour_start: Vec<u32>,
    lambda: Vec<f32>,
    delta: Vec<Vec3>,
    /// Per particle, the kernel sum, the constraint's gradient and its squared norm.
    density: Vec<f32>,
    grad: Vec<Vec3>,
    grad2: Vec<f32>,
    /// Per neighbour pair, the constraint's gradient and the kernel weight.
    grads: Vec<Vec3>,
    weights: Vec<f32>,
    /// Per particle, the walls' share of its density and that share's gradient.
    wall_share: Vec<f32>,
    wall_grad: Vec<Vec3>,
    /// Per collider, the particles that can meet it this substep, and the gradient of the
    /// wall's share it gave each.
    near: Vec<Vec<Plane>>,
    wall_parts: Vec<Vec<Vec3>>,
    /// Per particle, the collider that last pushed it out this substep and the push's
    /// direction (`u32::MAX`: none).
    contact: Vec<(u32, Vec3)>,
    /// Cells of the neighbour grid along each axis.
    dims: [u32; 3],
}

/// The cubic spline kernel (M4) of support `h`, and the constraint's constants for a
/// spacing. Its sharp peak makes its sum a faithful density: poly6's flat top let water
/// settle a third denser than its sum said.
#[derive(Debug, Clone, Copy)]
struct Kernel {
    h: f32,
    h2: f32,
    inv_h: f32,
    sigma: f32,
    /// The kernel sum of a particle at rest: one particle per spacing cubed.
    rest: f32,
    /// The relaxation added to the constraint's gradient norm.
    epsilon: f32,
    /// sigma / (h^2 rest): turns the spline's slope into the constraint's gradient.
    grad_scale: f32,
    /// The share of the kernel's integral beyond a plane at distance (i / WALL_SAMPLES) h.
    wall: [f32; WALL_SAMPLES + 1],
}

/// Samples of the wall's share over the kernel's reach.
const WALL_SAMPLES: usize = 32;

impl Kernel {
    fn new(spacing: f32) -> Kernel {
        let h = SUPPORT * spacing;
        let sigma = 8.0 / (std::f32::consts::PI * h.powi(3));
        let mut k = Kernel {
            h,
            h2: h * h,
            inv_h: 1.0 / h,
            sigma,
            rest: 1.0,
            epsilon: 0.0,
            grad_scale: 0.0,
            wall: [0.0; WALL_SAMPLES + 1],
        };
        // The kernel's integral over the half-space beyond a plane at distance z:
        // the integral from z to h of A(t) dt, where the slice at t holds
        // A(t) = 2 pi (integral from t to h of W(s) s ds).
        const STEPS: usize = 512;
        let ds = h / STEPS as f32;
        let mut slices = [0.0f32; STEPS + 1];
        for i in (0..STEPS).rev() {
            let s = (i as f32 + 0.5) * ds;
            slices[i] = slices[i + 1] + 2.0 * std::f32::consts::PI * k.w(s * s) * s * ds;
        }
        let mut beyond = [0.0f32; STEPS + 1];
        for i in (0..STEPS).rev() {
            beyond[i] = beyond[i + 1] + 0.5 * (slices[i] + slices[i + 1]) * ds;
        }
        for (j, w) in k.wall.iter_mut().enumerate() {
            *w = beyond[j * STEPS / WALL_SAMPLES];
        }
        let reach = SUPPORT.ceil() as i32;
        let mut grad2 = 0.0;
        for i in -reach..=reach {
            for j in -reach..=reach {
                for l in -reach..=reach {
                    let r = Vec3::new(i as f32, j as f32, l as f32) * spacing;
                    grad2 += k.grad(r).length_squared();
                }
            }
        }
        k.rest = spacing.powi(-3);
        k.grad_scale = sigma / (h * h * k.rest);
        k.epsilon = RELAXATION * grad2 / (k.rest * k.rest);
        k
    }

    fn w(&self, r2: f32) -> f32 {
        if r2 >= self.h2 {
            return 0.0;
        }
        let q = r2.sqrt() * self.inv_h;
        if q <= 0.5 {
            self.sigma * (6.0 * q * q * (q - 1.0) + 1.0)
        } else {
            let d = 1.0 - q;
            self.sigma * 2.0 * d * d * d
        }
    }

    /// The kernel weight and the constraint's gradient (over the rest sum) of a pair `r`
    /// apart. Branch-free: both pieces of the spline are evaluated and one is chosen, since
    /// which one a neighbour falls in is a coin toss the processor cannot predict.
    #[inline(always)]
    fn both(&self, r: Vec3) -> (f32, Vec3) {
        let r2 = r.length_squared().min(self.h2);
        let len = r2.sqrt();
        let q = len * self.inv_h;
        let d = 1.0 - q;
        let near = q <= 0.5;
        let w = if near { 6.0 * q * q * (q - 1.0) + 1.0 } else { 2.0 * d * d * d };
        // dW/dr over r: 6 (3q - 2) / h^2 near the centre, -6 (1 - q)^2 / (q h^2) beyond.
        let slope = if near { 6.0 * (3.0 * q - 2.0) } else { -6.0 * d * d / q.max(1e-6) };
        (self.sigma * w, r * (slope * self.grad_scale))
    }

    /// A wall at distance `d`: its share of a particle's density (the kernel's integral
    /// beyond it) and that share's rate of change with the distance.
    fn wall(&self, d: f32) -> (f32, f32) {
        let t = (d.max(0.0) * self.inv_h * WALL_SAMPLES as f32).min(WALL_SAMPLES as f32);
        let i = (t as usize).min(WALL_SAMPLES - 1);
        let (a, b) = (self.wall[i], self.wall[i + 1]);
        let f = t - i as f32;
        (a + (b - a) * f, (b - a) * WALL_SAMPLES as f32 * self.inv_h)
    }

    fn grad(&self, r: Vec3) -> Vec3 {
        let r2 = r.length_squared();
        if r2 >= self.h2 || r2 <= 1e-18 {
            return Vec3::ZERO;
        }
        let len = r2.sqrt();
        let q = len * self.inv_h;
        let dw = if q <= 0.5 {
            6.0 * q * (3.0 * q - 2.0)
        } else {
            let d = 1.0 - q;
            -6.0 * d * d
        };
        r * (self.sigma * self.inv_h * dw / len)
    }
}

impl Scratch {
    /// Bytes the working state holds.
    pub(crate) fn bytes(&self) -> usize {
        let v3 = size_of::<Vec3>();
        (self.x.capacity() + self.v.capacity() + self.p.capacity() + self.spare.capacity()) * v3
            + self.lost.capacity() * v3
            + (self.origin.capacity() + self.spare_origin.capacity() + self.lost_origin.capacity())
                * 8
            + (self.cell_of.capacity() + self.cell_start.capacity()) * 4
            + self.keyed.capacity() * 8
            + (self.neighbours.capacity() + self.neighbour_start.capacity()) * 4
            + self.grads.capacity() * v3
            + self.weights.capacity() * 4
            + (self.lambda.capacity() + self.wall_share.capacity()) * 4
            + (self.density.capacity() + self.grad2.capacity()) * 4
            + (self.delta.capacity() + self.wall_grad.capacity() + self.grad.capacity()) * v3
            + self.near.iter().map(|n| n.capacity() * size_of::<Plane>()).sum::<usize>()
            + self.wall_parts.iter().map(|n| n.capacity() * v3).sum::<usize>()
            + self.contact.capacity() * size_of::<(u32, Vec3)>()
    }
}

impl MpmWorld {
    /// Advance the particle fluid (every set of [`Solver::Sph`]) by `duration` seconds in
    /// substeps of [`SUBSTEP`] (the last one shorter); colliders move on with their
    /// velocities. Returns the substeps taken.
    pub(crate) fn advance_sph(&mut self, duration: f64) -> Result<usize, MpmError> {
        let Some(first) = self.sets.iter().find(|s| s.solver == Solver::Sph) else {
            return Ok(0);
        };
        let (spacing, mass) = (first.volume.cbrt(), first.mass);
        let kernel = Kernel::new(spacing);
        let mut scratch = std::mem::take(&mut self.sph);
        self.gather(&mut scratch);
        self.impulses.resize(self.colliders.len(), (Vec3::ZERO, Vec3::ZERO));
        let end = self.time + duration;
        let mut substeps = 0;
        let mut result = Ok(());
        while self.time < end - 1e-12 {
            let dt = (f64::from(SUBSTEP)).min(end - self.time) as f32;
            for c in &mut self.colliders {
                c.advance(dt);
            }
            if let Err(e) = self.sph_step(&mut scratch, &kernel, (spacing, mass), dt) {
                result = Err(e);
                break;
            }
            self.time += f64::from(dt);
            substeps += 1;
        }
        self.scatter(&mut scratch);
        self.sph = scratch;
        result.map(|()| substeps)
    }

    /// How much the particle fluid is compressed now: the mean and the largest excess of a
    /// particle's density over the rest density, as a share of it (a particle at the
    /// surface, short of neighbours, counts as not compressed). `None` without SPH water.
    pub fn fluid_compression(&self) -> Option<(f32, f32)> {
        let first = self.sets.iter().find(|s| s.solver == Solver::Sph)?;
        let kernel = Kernel::new(first.volume.cbrt());
        let mut s = Scratch::default();
        self.gather(&mut s);
        s.p.clone_from(&s.x);
        sort_by_cell(&mut s, kernel.h);
        neighbours(&mut s, kernel.h2);
        let mut sum = vec![kernel.w(0.0); s.p.len()];
        for i in 0..s.p.len() {
            let range = s.neighbour_start[i] as usize..s.neighbour_start[i + 1] as usize;
            for &j in &s.neighbours[range] {
                let w = kernel.w((s.p[i] - s.p[j as usize]).length_squared());
                sum[i] += w;
                sum[j as usize] += w;
            }
        }
        let excess: Vec<f32> = sum.iter().map(|d| (d / kernel.rest - 1.0).max(0.0)).collect();
        let mean = excess.iter().sum::<f32>() / excess.len().max(1) as f32;
        Some((mean, excess.iter().copied().fold(0.0, f32::max)))
    }

    /// Water particles that have left the domain: lost.
    pub fn lost_particles(&self) -> usize {
        self.sets
            .iter()
            .filter(|s| s.solver == Solver::Sph)
            .flat_map(|s| s.x.iter())
            .filter(|x| !self.domain.contains(**x))
            .count()
    }

    /// Collect the particles still in the domain.
    fn gather(&self, s: &mut Scratch) {
        s.x.clear();
        s.v.clear();
        s.origin.clear();
        s.lost.clear();
        s.lost_origin.clear();
        for (k, set) in self.sets.iter().enumerate() {
            if set.solver != Solver::Sph {
                continue;
            }
            for (i, (x, v)) in set.x.iter().zip(&set.v).enumerate() {
                if self.domain.contains(*x) {
                    s.x.push(*x);
                    s.v.push(*v);
                    s.origin.push((k as u32, i as u32));
                }
            }
        }
    }

    /// Put the particles back where they came from; those lost on the way stay still.
    fn scatter(&mut self, s: &mut Scratch) {
        self.drop_lost(s);
        for ((x, v), &(k, i)) in s.x.iter().zip(&s.v).zip(&s.origin) {
            let set = &mut self.sets[k as usize];
            set.x[i as usize] = *x;
            set.v[i as usize] = *v;
        }
        for (x, &(k, i)) in s.lost.iter().zip(&s.lost_origin) {
            let set = &mut self.sets[k as usize];
            set.x[i as usize] = *x;
            set.v[i as usize] = Vec3::ZERO;
        }
    }

    /// Take the particles that have left the domain out of the fluid: lost water, which
    /// no longer meets the rest (lying at the domain's edge, it would hold up the water
    /// behind it).
    fn drop_lost(&self, s: &mut Scratch) {
        let mut kept = 0;
        for i in 0..s.x.len() {
            let x = s.x[i];
            if self.domain.contains(x) {
                s.x[kept] = x;
                s.v[kept] = s.v[i];
                s.origin[kept] = s.origin[i];
                kept += 1;
            } else {
                s.lost.push(x);
                s.lost_origin.push(s.origin[i]);
            }
        }
        s.x.truncate(kept);
        s.v.truncate(kept);
        s.origin.truncate(kept);
    }

    /// One substep of `dt`: predict, find neighbours, solve the density constraint (the
    /// walls' share of each particle's density included) with the walls' push, take the
    /// velocities from the moves, smooth them (XSPH).
    fn sph_step(
        &mut self,
        s: &mut Scratch,
        k: &Kernel,
        (spacing, mass): (f32, f32),
        dt: f32,
    ) -> Result<(), MpmError> {
        let g = self.gravity;
        self.drop_lost(s);
        let n = s.x.len();
        s.v.iter_mut().for_each(|v| *v += g * dt);
        s.p.clear();
        s.p.extend(s.x.iter().zip(&s.v).map(|(x, v)| *x + *v * dt));
        sort_by_cell(s, k.h);
        neighbours(s, k.h2);
        self.near_colliders(s, k.h + spacing);
        let per_metre = mass / dt;
        s.grads.resize(s.neighbours.len(), Vec3::ZERO);
        s.weights.resize(s.neighbours.len(), 0.0);
        s.lambda.resize(n, 0.0);
        s.delta.resize(n, Vec3::ZERO);
        s.contact.clear();
        s.contact.resize(n, (u32::MAX, Vec3::ZERO));
        for _ in 0..ITERATIONS {
            self.wall_terms(s, k);
            // Each pair once: what it adds to one particle's sums it adds to the other's,
            // its gradient turned about.
            s.density.clear();
            s.density.resize(n, k.w(0.0));
            s.grad.clone_from(&s.wall_grad);
            s.grad2.clear();
            s.grad2.resize(n, 0.0);
            let (p, nb, start) = (&s.p, &s.neighbours, &s.neighbour_start);
            for i in 0..n {
                let pi = p[i];
                let range = start[i] as usize..start[i + 1] as usize;
                let (mut density, mut grad, mut grad2) = (0.0, Vec3::ZERO, 0.0);
                for ((&j, w), g) in nb[range.clone()]
                    .iter()
                    .zip(&mut s.weights[range.clone()])
                    .zip(&mut s.grads[range])
                {
                    let j = j as usize;
                    let (wj, gj) = k.both(pi - p[j]);
                    *w = wj;
                    *g = gj;
                    let g2 = gj.length_squared();
                    density += wj;
                    grad += gj;
                    grad2 += g2;
                    s.density[j] += wj;
                    s.grad[j] -= gj;
                    s.grad2[j] += g2;
                }
                s.density[i] += density;
                s.grad[i] += grad;
                s.grad2[i] += grad2;
            }
            for i in 0..n {
                let c = (s.density[i] / k.rest + s.wall_share[i] - 1.0).max(0.0);
                s.lambda[i] = -c / (s.grad2[i] + s.grad[i].length_squared() + k.epsilon);
            }
            let lambda = &s.lambda;
            s.delta.iter_mut().zip(lambda.iter().zip(&s.wall_grad)).for_each(|(d, (l, g))| {
                *d = *l * *g;
            });
            for i in 0..n {
                let range = start[i] as usize..start[i + 1] as usize;
                let mut sum = Vec3::ZERO;
                for (&j, g) in nb[range.clone()].iter().zip(&s.grads[range]) {
                    let push = (lambda[i] + lambda[j as usize]) * *g;
                    sum += push;
                    s.delta[j as usize] -= push;
                }
                s.delta[i] += sum;
            }
            self.take_wall_impulses(s, per_metre);
            s.p.iter_mut().zip(&s.delta).for_each(|(p, d)| *p += *d);
            self.push_out_of_colliders(s, 0.5 * spacing, per_metre);
        }
        for ((v, p), x) in s.v.iter_mut().zip(&s.p).zip(&s.x) {
            *v = (*p - *x) / dt;
        }
        self.inelastic_walls(s, mass);
        // XSPH: each particle's velocity drawn towards its neighbours' (the kernel weights
        // of the last iteration).
        s.delta.clear();
        s.delta.resize(n, Vec3::ZERO);
        let (v, nb, start) = (&s.v, &s.neighbours, &s.neighbour_start);
        for i in 0..n {
            let range = start[i] as usize..start[i + 1] as usize;
            let mut sum = Vec3::ZERO;
            for (&j, w) in nb[range.clone()].iter().zip(&s.weights[range]) {
                let pull = (v[j as usize] - v[i]) * *w;
                sum += pull;
                s.delta[j as usize] -= pull;
            }
            s.delta[i] += sum;
        }
        let scale = VISCOSITY / k.rest;
        s.delta.iter_mut().for_each(|d| *d *= scale);
        s.v.iter_mut().zip(&s.delta).for_each(|(v, d)| *v += *d);
        std::mem::swap(&mut s.x, &mut s.p);
        match s.x.iter().zip(&s.v).position(|(x, v)| !x.is_finite() || !v.is_finite()) {
            Some(i) => Err(MpmError::NotFinite { set: s.origin[i].0 as usize }),
            None => Ok(()),
        }
    }

    /// Each particle's share of density from the walls within the kernel's reach (as if
    /// they were water), and that share's gradient; per collider, what it gave each
    /// particle near it.
    fn wall_terms(&self, s: &mut Scratch, k: &Kernel) {
        let n = s.p.len();
        s.wall_share.clear();
        s.wall_share.resize(n, 0.0);
        s.wall_grad.clear();
        s.wall_grad.resize(n, Vec3::ZERO);
        s.wall_parts.resize(self.colliders.len(), Vec::new());
        for (near, parts) in s.near.iter().zip(&mut s.wall_parts) {
            parts.clear();
            for plane in near {
                let i = plane.particle as usize;
                let (share, slope) = k.wall(plane.distance(s.p[i]));
                let grad = plane.normal * slope;
                s.wall_share[i] += share;
                s.wall_grad[i] += grad;
                parts.push(grad);
            }
        }
    }

    /// The momentum the walls' share of the density constraint gave the water this
    /// iteration, taken from each collider.
    fn take_wall_impulses(&mut self, s: &Scratch, per_metre: f32) {
        for (k, (c, (near, parts))) in
            self.colliders.iter().zip(s.near.iter().zip(&s.wall_parts)).enumerate()
        {
            let (mut linear, mut angular) = (Vec3::ZERO, Vec3::ZERO);
            for (plane, grad) in near.iter().zip(parts) {
                let i = plane.particle;
                let impulse = -s.lambda[i as usize] * *grad * per_metre;
                linear += impulse;
                angular += (s.p[i as usize] - c.sdf.centre()).cross(impulse);
            }
            let slot = &mut self.impulses[k];
            slot.0 += linear;
            slot.1 += angular;
        }
    }

    /// Per collider, the particles within the kernel's reach of it (and a spacing more)
    /// this substep, each with the collider's tangent plane at its predicted position: the
    /// substep's iterations move a particle a fraction of a spacing, over which the plane
    /// stands for the surface.
    fn near_colliders(&self, s: &mut Scratch, reach: f32) {
        s.near.resize(self.colliders.len(), Vec::new());
        for (c, near) in self.colliders.iter().zip(&mut s.near) {
            near.clear();
            for (i, p) in s.p.iter().enumerate() {
                if c.sdf.surely_beyond(*p, reach) || c.sdf.distance(*p) >= reach {
                    continue;
                }
                let (d, normal) = c.sdf.query(*p);
                near.push(Plane { particle: i as u32, normal, offset: d - normal.dot(*p) });
            }
        }
    }

    /// A wall a particle was pushed out of stops it (water does not bounce): it leaves the
    /// substep no faster away from the wall than the wall moves, and the momentum taken off
    /// goes back to the collider. Without this, a particle squeezed into a gap narrower
    /// than itself (a scoop's floor lowered near a tank's) was pushed out of each wall in
    /// turn, left with the pushes as velocity, and sprayed the tank.
    fn inelastic_walls(&mut self, s: &mut Scratch, mass: f32) {
        for (i, &(k, normal)) in s.contact.iter().enumerate() {
            let Some(c) = self.colliders.get(k as usize) else { continue };
            let p = s.p[i];
            let away = (s.v[i] - c.velocity_at(p)).dot(normal);
            if away > 0.0 {
                let taken = normal * away;
                s.v[i] -= taken;
                let slot = &mut self.impulses[k as usize];
                slot.0 += taken * mass;
                slot.1 += (p - c.sdf.centre()).cross(taken * mass);
            }
        }
    }

    /// Keep every particle `radius` outside each collider, moved along the wall's normal;
    /// each push is momentum given to the water, taken from the collider (`per_metre`: a
    /// particle's mass over the substep).
    fn push_out_of_colliders(&mut self, s: &mut Scratch, radius: f32, per_metre: f32) {
        for (k, (c, near)) in self.colliders.iter().zip(&s.near).enumerate() {
            let (mut linear, mut angular) = (Vec3::ZERO, Vec3::ZERO);
            for plane in near {
                let i = plane.particle as usize;
                // The plane tells which particles are near the surface; those are asked of
                // the surface itself, since in a concave corner (a tank's floor meeting its
                // wall) the nearest face changes under the particle, and a plane of one
                // face let water through the other.
                if plane.distance(s.p[i]) >= 2.0 * radius || c.sdf.distance(s.p[i]) >= radius {
                    continue;
                }
                let (d, normal) = c.sdf.query(s.p[i]);
                let push = normal * (radius - d);
                s.p[i] += push;
                s.contact[i] = (k as u32, normal);
                let impulse = -push * per_metre;
                linear += impulse;
                angular += (s.p[i] - c.sdf.centre()).cross(impulse);
            }
            let slot = &mut self.impulses[k];
            slot.0 += linear;
            slot.1 += angular;
        }
    }
}

/// A collider's tangent plane near a particle.
#[derive(Debug, Clone, Copy)]
struct Plane {
    particle: u32,
    normal: Vec3,
    offset: f32,
}

impl Plane {
    fn distance(&self, p: Vec3) -> f32 {
        self.normal.dot(p) + self.offset
    }
}

/// Reorder the particles by their predicted cell (a stable sort on the cell's index
/// over the particles' box), so that neighbours lie near each other in memory and each
/// cell's particles form one run of `cell_of`. No table spans the cells: water spread
/// over the scene would make one of millions.
fn sort_by_cell(s: &mut Scratch, h: f32) {
    let (lo, hi) =
        s.p.iter()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let dims = ((hi - lo) / h).ceil().max(Vec3::ONE).as_uvec3() + 1;
    s.keyed.clear();
    s.keyed.extend(s.p.iter().enumerate().map(|(i, p)| {
        let c = ((*p - lo) / h).floor().max(Vec3::ZERO).as_uvec3().min(dims - 1);
        ((c.z * dims.y + c.y) * dims.x + c.x, i as u32)
    }));
    // (cell, index) pairs are all distinct: the unstable sort is deterministic.
    s.keyed.sort_unstable();
    s.cell_of.clear();
    s.cell_of.extend(s.keyed.iter().map(|&(c, _)| c));
    // Where each cell's run starts, while the table is not much longer than the
    // particles; beyond that the runs are found by bisection.
    let cells = (dims.x * dims.y * dims.z) as usize;
    s.cell_start.clear();
    if cells <= 8 * s.keyed.len() + 4096 {
        s.cell_start.resize(cells + 1, 0);
        for &c in &s.cell_of {
            s.cell_start[c as usize + 1] += 1;
        }
        for c in 0..cells {
            s.cell_start[c + 1] += s.cell_start[c];
        }
    }
    fn gather<T: Copy>(a: &mut Vec<T>, into: &mut Vec<T>, keyed: &[(u32, u32)]) {
        into.clear();
        into.extend(keyed.iter().map(|&(_, i)| a[i as usize]));
        std::mem::swap(a, into);
    }
    gather(&mut s.x, &mut s.spare, &s.keyed);
    gather(&mut s.v, &mut s.spare, &s.keyed);
    gather(&mut s.p, &mut s.spare, &s.keyed);
    let mut origin = std::mem::take(&mut s.spare_origin);
    gather(&mut s.origin, &mut origin, &s.keyed);
    s.spare_origin = origin;
    s.dims = dims.to_array();
}

/// Each particle's neighbours within the kernel radius that come after it in the sorted
/// order, so that each pair is listed once: from its own cell row, the particles after it;
/// from the rows ahead of it (the next row in its layer, three in the layer above), all.
/// In cell order.
fn neighbours(s: &mut Scratch, h2: f32) {
    let [dx, dy, dz] = s.dims;
    s.neighbour_start.clear();
    s.neighbour_start.push(0);
    s.neighbours.clear();
    let mut count = 0usize;
    for (i, &pi) in s.p.iter().enumerate() {
        let c = s.cell_of[i];
        let (cx, cy, cz) = (c % dx, (c / dx) % dy, c / (dx * dy));
        let rows =
            [(cz, cy), (cz, cy + 1), (cz + 1, cy.wrapping_sub(1)), (cz + 1, cy), (cz + 1, cy + 1)];
        for (row_index, &(z, y)) in rows.iter().enumerate() {
            if z >= dz || y >= dy {
                continue;
            }
            let row = (z * dy + y) * dx;
            let (a, b) = (row + cx.saturating_sub(1), row + (cx + 1).min(dx - 1));
            let (from, to) = if s.cell_start.is_empty() {
                let from = s.cell_of.partition_point(|&c| c < a) as u32;
                (from, s.cell_of.partition_point(|&c| c <= b) as u32)
            } else {
                (s.cell_start[a as usize], s.cell_start[b as usize + 1])
            };
            // In its own row, only the particles after it (those before have listed it).
            let from = if row_index == 0 { i as u32 + 1 } else { from };
            if from >= to {
                continue;
            }
            // Every candidate is written and only those within reach are kept (the count
            // moves on): a branch here would be mispredicted most of the time.
            s.neighbours.resize(count + (to - from) as usize, 0);
            for j in from..to {
                s.neighbours[count] = j;
                count += usize::from((pi - s.p[j as usize]).length_squared() < h2);
            }
            s.neighbours.truncate(count);
        }
        s.neighbour_start.push(count as u32);
    }
}
