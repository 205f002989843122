//! Continuum materials: elasto-plastic dough, weakly compressible liquid, elastic solid.

use glam::Mat3;
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use wide::f32x8;

/// A material and its parameters (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Material {
    /// Corotated elasticity with von Mises plasticity on the Hencky strain.
    Dough { youngs: f32, poisson: f32, density: f32, yield_stress: f32 },
    /// Only the volume ratio J is tracked; pressure from a bulk modulus.
    Liquid { density: f32, bulk_modulus: f32 },
    /// Corotated elasticity, for tests.
    Elastic { youngs: f32, poisson: f32, density: f32 },
}

impl Material {
    /// The dough of every dough task (TASKS.md): E = 1e5 Pa, nu = 0.3, 600 kg/m^3, 2000 Pa.
    pub fn dough() -> Material {
        Material::Dough { youngs: 1e5, poisson: 0.3, density: 600.0, yield_stress: 2000.0 }
    }

    /// Water, weakly compressible: the reference WCSPH's stiffness, 5e4 Pa, far below the
    /// real bulk modulus, keeps the time step usable (waves at 7 m/s) while the density
    /// changes by about a percent at the bottom of a full cup.
    pub fn water() -> Material {
        Material::Liquid { density: 1000.0, bulk_modulus: 5e4 }
    }

    pub fn density(&self) -> f32 {
        match *self {
            Material::Dough { density, .. }
            | Material::Liquid { density, .. }
            | Material::Elastic { density, .. } => density,
        }
    }

    /// Lame parameters (mu, lambda) of the solids; (0, K) for the liquid.
    pub fn lame(&self) -> (f32, f32) {
        match *self {
            Material::Dough { youngs: e, poisson: nu, .. }
            | Material::Elastic { youngs: e, poisson: nu, .. } => {
                (e / (2.0 * (1.0 + nu)), e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)))
            }
            Material::Liquid { bulk_modulus, .. } => (0.0, bulk_modulus),
        }
    }

    /// Speed of the fastest elastic wave, m/s (for the time-step limit).
    pub fn wave_speed(&self) -> f32 {
        let (mu, lambda) = self.lame();
        ((lambda + 2.0 * mu) / self.density()).sqrt()
    }

    pub fn is_liquid(&self) -> bool {
        matches!(self, Material::Liquid { .. })
    }

    /// Kirchhoff stress of a solid with deformation gradient `f` (corotated model).
    pub fn kirchhoff(&self, f: Mat3) -> Mat3 {
        let (mu, lambda) = self.lame();
        let (u, _, vt) = svd(f);
        let r = u * vt;
        let j = f.determinant();
        (f - r) * f.transpose() * (2.0 * mu) + Mat3::IDENTITY * (lambda * (j - 1.0) * j)
    }

    /// The end of a substep for a solid, from one SVD of the trial deformation gradient: the
    /// gradient projected onto the yield surface (dough) and its Kirchhoff stress, which in
    /// the singular basis is diagonal: 2 mu (s - 1) s + lambda (J - 1) J.
    pub fn update(&self, f_trial: Mat3) -> (Mat3, Mat3) {
        self.finish_update(svd(f_trial))
    }

    /// [`Material::update`] of `LANES` particles at once (see [`svd_lanes`]).
    pub fn update_lanes(&self, f_trial: &[Mat3; LANES]) -> [(Mat3, Mat3); LANES] {
        let (mu, lambda) = self.lame();
        let SvdLanes { u, s, v, degenerate } = svd_soa(f_trial);
        let s = match *self {
            Material::Dough { yield_stress, .. } => {
                project_singular_values_lanes(s, yield_stress / (2.0 * mu))
            }
            _ => s,
        };
        let j = s[0] * s[1] * s[2];
        let tau = s.map(|s| (s - 1.0) * s * (2.0 * mu) + (j - 1.0) * j * lambda);
        // F = sum_k s_k u_k v_k^T and stress = sum_k tau_k u_k u_k^T, column by column.
        let f: Columns = std::array::from_fn(|c| {
            std::array::from_fn(|r| {
                (0..3).map(|k| u[k][r] * (s[k] * v[k][c])).fold(f32x8::ZERO, |a, b| a + b)
            })
        });
        let stress: Columns = std::array::from_fn(|c| {
            std::array::from_fn(|r| {
                (0..3).map(|k| u[k][r] * (tau[k] * u[k][c])).fold(f32x8::ZERO, |a, b| a + b)
            })
        });
        let (f, stress) = (lanes_of(f), lanes_of(stress));
        std::array::from_fn(|l| {
            if degenerate & (1 << l) != 0 {
                return self.update(f_trial[l]);
            }
            (f[l], stress[l])
        })
    }

    fn finish_update(&self, (u, sigma, vt): (Mat3, [f32; 3], Mat3)) -> (Mat3, Mat3) {
        let (mu, lambda) = self.lame();
        let sigma = match *self {
            Material::Dough { yield_stress, .. } => {
                project_singular_values(sigma, yield_stress / (2.0 * mu))
            }
            _ => sigma,
        };
        let j = sigma[0] * sigma[1] * sigma[2];
        let f = u * Mat3::from_diagonal(glam::Vec3::from(sigma)) * vt;
        let tau = sigma.map(|s| 2.0 * mu * (s - 1.0) * s + lambda * (j - 1.0) * j);
        (f, u * Mat3::from_diagonal(glam::Vec3::from(tau)) * u.transpose())
    }

    /// Project a trial deformation gradient back onto the yield surface (dough), with the
    /// singular values clamped at >= 0.05 before the logarithm.
    pub fn plastic_projection(&self, f: Mat3) -> Mat3 {
        let Material::Dough { yield_stress, .. } = *self else { return f };
        let (mu, _) = self.lame();
        let (u, sigma, vt) = svd(f);
        let s = Mat3::from_diagonal(glam::Vec3::from(project_singular_values(
            sigma,
            yield_stress / (2.0 * mu),
        )));
        u * s * vt
    }
}

/// Von Mises return mapping on the Hencky strain of singular values `sigma`: the deviator
/// of log(sigma) is shrunk to at most `radius`; singular values are clamped at >= 0.05.
fn project_singular_values(sigma: [f32; 3], radius: f32) -> [f32; 3] {
    let eps = sigma.map(|s| s.max(0.05).ln());
    let mean = (eps[0] + eps[1] + eps[2]) / 3.0;
    let dev = eps.map(|e| e - mean);
    let norm = (dev[0] * dev[0] + dev[1] * dev[1] + dev[2] * dev[2]).sqrt();
    // Deviatoric Kirchhoff stress 2 mu |dev eps| against the von Mises radius.
    let excess = norm - radius;
    let eps = if excess > 0.0 && norm > 0.0 {
        std::array::from_fn(|k| eps[k] - excess * dev[k] / norm)
    } else {
        eps
    };
    eps.map(f32::exp)
}

/// [`project_singular_values`] of `LANES` particles at once.
fn project_singular_values_lanes(sigma: [f32x8; 3], radius: f32) -> [f32x8; 3] {
    let eps = sigma.map(|s| s.max(f32x8::splat(0.05)).ln());
    let mean = (eps[0] + eps[1] + eps[2]) * (1.0 / 3.0);
    let dev = eps.map(|e| e - mean);
    let norm = (dev[0] * dev[0] + dev[1] * dev[1] + dev[2] * dev[2]).sqrt();
    let excess = norm - radius;
    let yielding = excess.simd_gt(f32x8::ZERO) & norm.simd_gt(f32x8::ZERO);
    if !yielding.any() {
        return sigma.map(|s| s.max(f32x8::splat(0.05)));
    }
    // Lanes inside the yield surface keep their clamped values bit for bit, whatever
    // their neighbours do.
    let shrink = yielding.select(excess / norm, f32x8::ZERO);
    std::array::from_fn(|k| {
        yielding.select((eps[k] - dev[k] * shrink).exp(), sigma[k].max(f32x8::splat(0.05)))
    })
}

/// Singular value decomposition f = U diag(sigma) V^T with proper rotations U and V, the
/// singular values in decreasing order (the last negative when f mirrors).
///
/// Cyclic Jacobi on the symmetric f^T f, in f32, gives V and sigma^2 (the rotation
/// formulas with tau = s / (1 + c), which keep the update stable); U's first two columns
/// are f v / sigma, Gram-Schmidt kept, and the third their cross product, so U is a
/// rotation even where f is nearly singular. Deformation gradients are near rotations, so
/// two or three sweeps reach f32 precision: several times faster than a general SVD, and
/// `svd_reference` (nalgebra) checks it in the tests.
pub fn svd(f: Mat3) -> (Mat3, [f32; 3], Mat3) {
    use glam::Vec3;
    let a = f.transpose() * f;
    // The symmetric matrix as its diagonal and its upper triangle (01, 02, 12).
    let mut d = [a.x_axis.x, a.y_axis.y, a.z_axis.z];
    let mut o = [a.y_axis.x, a.z_axis.x, a.z_axis.y];
    let mut v = [Vec3::X, Vec3::Y, Vec3::Z];
    let scale = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    for _ in 0..6 {
        if o[0] * o[0] + o[1] * o[1] + o[2] * o[2] <= 1e-12 * scale {
            break;
        }
        // The pairs (p, q), the off-diagonal entry between them, and the third index r
        // with the entries (r, p) and (r, q).
        for (p, q, pq, rp, rq) in [(0, 1, 0, 1, 2), (0, 2, 1, 0, 2), (1, 2, 2, 0, 1)] {
            let apq = o[pq];
            if apq == 0.0 {
                continue;
            }
            let theta = (d[q] - d[p]) / (2.0 * apq);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            let tau = s / (1.0 + c);
            d[p] -= t * apq;
            d[q] += t * apq;
            o[pq] = 0.0;
            let (arp, arq) = (o[rp], o[rq]);
            o[rp] = arp - s * (arq + tau * arp);
            o[rq] = arq + s * (arp - tau * arq);
            let (vp, vq) = (v[p], v[q]);
            v[p] = vp - (vq + vp * tau) * s;
            v[q] = vq + (vp - vq * tau) * s;
        }
    }
    finish_svd(f, d, v)
}

/// The end of an SVD: eigenvalues `d` of f^T f with eigenvectors `v` sorted, and U built
/// from f v.
fn finish_svd(f: Mat3, d: [f32; 3], v: [glam::Vec3; 3]) -> (Mat3, [f32; 3], Mat3) {
    use glam::Vec3;
    // Largest eigenvalue first; V stays a rotation (the third axis is the cross product).
    let mut order = [0usize, 1, 2];
    if d[order[0]] < d[order[1]] {
        order.swap(0, 1);
    }
    if d[order[1]] < d[order[2]] {
        order.swap(1, 2);
    }
    if d[order[0]] < d[order[1]] {
        order.swap(0, 1);
    }
    let (v0, v1) = (v[order[0]], v[order[1]]);
    let v2 = v0.cross(v1);
    let (a0, a1) = (f * v0, f * v1);
    let s0 = a0.length();
    let u0 = if s0 > 1e-20 { a0 / s0 } else { Vec3::X };
    // Gram-Schmidt keeps u1 orthogonal to u0 when the singular values are close.
    let a1 = a1 - u0 * u0.dot(a1);
    let s1 = a1.length();
    let u1 = if s1 > 1e-20 { a1 / s1 } else { u0.any_orthonormal_vector() };
    let u2 = u0.cross(u1);
    let s2 = u2.dot(f * v2);
    (Mat3::from_cols(u0, u1, u2), [s0, s1, s2], Mat3::from_cols(v0, v1, v2).transpose())
}

/// Particles whose SVDs are taken together by [`svd_lanes`].
pub const LANES: usize = 8;

/// One Jacobi rotation in the (p, q) plane on every lane where `active` is set: `d` =
/// (a_pp, a_qq), `o` = (a_pq, a_rp, a_rq), `v` = eigenvector columns p and q.
#[inline(always)]
fn jacobi_rotation_lanes(
    d: [&mut f32x8; 2],
    o: [&mut f32x8; 3],
    v: [&mut [f32x8; 3]; 2],
    active: f32x8,
) {
    let [dp, dq] = d;
    let [opq, orp, orq] = o;
    let [vp, vq] = v;
    let zero = f32x8::ZERO;
    let one = f32x8::ONE;
    let apq = *opq;
    let rotate = active & !apq.simd_eq(zero);
    let theta = (*dq - *dp) / (rotate.select(apq, one) * 2.0);
    let sign = theta.simd_lt(zero).select(-one, one);
    let t = sign / (theta.abs() + (theta * theta + one).sqrt());
    let t = rotate.select(t, zero);
    let c = one / (t * t + one).sqrt();
    let s = t * c;
    let tau = s / (one + c);
    *dp -= t * apq;
    *dq += t * apq;
    *opq = rotate.select(zero, apq);
    let (arp, arq) = (*orp, *orq);
    *orp = arp - s * (arq + tau * arp);
    *orq = arq + s * (arp - tau * arq);
    for k in 0..3 {
        let (a, b) = (vp[k], vq[k]);
        vp[k] = a - s * (b + tau * a);
        vq[k] = b + s * (a - tau * b);
    }
}

/// [`svd`] of `LANES` matrices at once. The Jacobi sweeps are latency-bound (two square
/// roots and three divisions a rotation, each waiting on the last); running independent
/// matrices side by side in SIMD lanes (`wide`), one rotation step at a time, hides that.
/// Each lane sweeps until its own matrix has converged, so a lane's result does not
/// depend on its neighbours.
pub fn svd_lanes(f: &[Mat3; LANES]) -> [(Mat3, [f32; 3], Mat3); LANES] {
    let soa = svd_soa(f);
    let s = soa.s.map(|x| x.to_array());
    let (u, v) = (lanes_of(soa.u), lanes_of(soa.v));
    std::array::from_fn(|l| {
        if soa.degenerate & (1 << l) != 0 {
            // A (nearly) singular matrix: the careful scalar path picks the free axes.
            return svd(f[l]);
        }
        (u[l], [s[0][l], s[1][l], s[2][l]], v[l].transpose())
    })
}

/// Three vectors of lanes: a 3 x 3 matrix per lane, by columns.
type Columns = [[f32x8; 3]; 3];

/// Every lane of `m` as a matrix.
fn lanes_of(m: Columns) -> [Mat3; LANES] {
    let a = m.map(|c| c.map(|x| x.to_array()));
    let mut out = [Mat3::ZERO; LANES];
    for (l, m) in out.iter_mut().enumerate() {
        *m = Mat3::from_cols(
            glam::Vec3::new(a[0][0][l], a[0][1][l], a[0][2][l]),
            glam::Vec3::new(a[1][0][l], a[1][1][l], a[1][2][l]),
            glam::Vec3::new(a[2][0][l], a[2][1][l], a[2][2][l]),
        );
    }
    out
}

/// `LANES` matrices as columns of lanes.
fn columns(f: &[Mat3; LANES]) -> Columns {
    std::array::from_fn(|c| {
        std::array::from_fn(|r| f32x8::new(std::array::from_fn(|l| f[l].col(c)[r])))
    })
}

/// The SVDs of [`svd_lanes`], lane by lane: U and V by columns, the singular values, and
/// a bit for each lane too close to singular for this path.
struct SvdLanes {
    u: Columns,
    s: [f32x8; 3],
    v: Columns,
    degenerate: u32,
}

fn svd_soa(f: &[Mat3; LANES]) -> SvdLanes {
    let a: [Mat3; LANES] = std::array::from_fn(|l| f[l].transpose() * f[l]);
    let lanes = |g: &dyn Fn(&Mat3) -> f32| f32x8::new(std::array::from_fn(|l| g(&a[l])));
    let [mut d0, mut d1, mut d2] =
        [lanes(&|m| m.x_axis.x), lanes(&|m| m.y_axis.y), lanes(&|m| m.z_axis.z)];
    let [mut o01, mut o02, mut o12] =
        [lanes(&|m| m.y_axis.x), lanes(&|m| m.z_axis.x), lanes(&|m| m.z_axis.y)];
    let (zero, one) = (f32x8::ZERO, f32x8::ONE);
    let [mut v0, mut v1, mut v2] = [[one, zero, zero], [zero, one, zero], [zero, zero, one]];
    let scale = (d0 * d0 + d1 * d1 + d2 * d2) * 1e-12;
    for _ in 0..6 {
        let active = (o01 * o01 + o02 * o02 + o12 * o12).simd_gt(scale);
        if !active.any() {
            break;
        }
        // The rows are borrowed apart, so each rotation sees its own.
        jacobi_rotation_lanes(
            [&mut d0, &mut d1],
            [&mut o01, &mut o02, &mut o12],
            [&mut v0, &mut v1],
            active,
        );
        jacobi_rotation_lanes(
            [&mut d0, &mut d2],
            [&mut o02, &mut o01, &mut o12],
            [&mut v0, &mut v2],
            active,
        );
        jacobi_rotation_lanes(
            [&mut d1, &mut d2],
            [&mut o12, &mut o01, &mut o02],
            [&mut v1, &mut v2],
            active,
        );
    }
    // Largest eigenvalue first (three compare-and-swaps per lane); V stays a rotation
    // because its third axis is the cross product of the first two.
    let mut d = [d0, d1, d2];
    let mut v = [v0, v1, v2];
    for (a, b) in [(0, 1), (1, 2), (0, 1)] {
        let swap = d[a].simd_lt(d[b]);
        (d[a], d[b]) = (swap.select(d[b], d[a]), swap.select(d[a], d[b]));
        let (va, vb) = (v[a], v[b]);
        v[a] = std::array::from_fn(|k| swap.select(vb[k], va[k]));
        v[b] = std::array::from_fn(|k| swap.select(va[k], vb[k]));
    }
    let v2 = cross(v[0], v[1]);
    let fm = columns(f);
    let apply = |x: [f32x8; 3]| -> [f32x8; 3] {
        std::array::from_fn(|r| fm[0][r] * x[0] + fm[1][r] * x[1] + fm[2][r] * x[2])
    };
    let a0 = apply(v[0]);
    let s0 = dot(a0, a0).sqrt();
    let u0 = a0.map(|c| c / s0);
    // Gram-Schmidt keeps u1 orthogonal to u0 when the singular values are close.
    let a1 = apply(v[1]);
    let along = dot(u0, a1);
    let a1: [f32x8; 3] = std::array::from_fn(|k| a1[k] - u0[k] * along);
    let s1 = dot(a1, a1).sqrt();
    let u1 = a1.map(|c| c / s1);
    let u2 = cross(u0, u1);
    let s2 = dot(u2, apply(v2));
    let tiny = f32x8::splat(1e-20);
    let degenerate = (s0.simd_le(tiny) | s1.simd_le(tiny)).to_bitmask();
    SvdLanes { u: [u0, u1, u2], s: [s0, s1, s2], v: [v[0], v[1], v2], degenerate }
}

fn dot(a: [f32x8; 3], b: [f32x8; 3]) -> f32x8 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f32x8; 3], b: [f32x8; 3]) -> [f32x8; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// nalgebra's general SVD, made proper rotations: the reference `svd` is tested against.
pub fn svd_reference(f: Mat3) -> (Mat3, [f32; 3], Mat3) {
    let m = Matrix3::from_column_slice(&f.to_cols_array());
    let s = m.svd(true, true);
    let (Some(u), Some(vt)) = (s.u, s.v_t) else {
        return (Mat3::IDENTITY, [1.0; 3], Mat3::IDENTITY);
    };
    let mut u = Mat3::from_cols_slice(u.as_slice());
    let mut vt = Mat3::from_cols_slice(vt.as_slice());
    let mut sigma = [s.singular_values[0], s.singular_values[1], s.singular_values[2]];
    if u.determinant() < 0.0 {
        u.z_axis = -u.z_axis;
        sigma[2] = -sigma[2];
    }
    if vt.determinant() < 0.0 {
        let flip = glam::Vec3::new(1.0, 1.0, -1.0);
        vt = Mat3::from_cols(vt.x_axis * flip, vt.y_axis * flip, vt.z_axis * flip);
        sigma[2] = -sigma[2];
    }
    (u, sigma, vt)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic stream of numbers in [-1, 1] (xorshift32 from `seed`).
    fn uniform(mut state: u32) -> impl FnMut() -> f32 {
        move || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state as f32 / u32::MAX as f32 * 2.0 - 1.0
        }
    }

    #[test]
    fn the_fast_svd_agrees_with_nalgebra_on_many_matrices() {
        // A deterministic spread of deformation gradients: near identity, sheared,
        // squashed, nearly singular, mirrored, with repeated singular values.
        let mut next = uniform(0x1234_5678_u32);
        let mut cases: Vec<Mat3> = (0..2000)
            .map(|k| {
                let scale = [0.3, 1.0, 3.0][k % 3];
                Mat3::IDENTITY + Mat3::from_cols_array(&std::array::from_fn(|_| next() * scale))
            })
            .collect();
        cases.push(Mat3::IDENTITY);
        cases.push(Mat3::from_diagonal(glam::Vec3::new(2.0, 2.0, 0.5)));
        cases.push(Mat3::from_diagonal(glam::Vec3::new(1.0, 1.0, -1.0)));
        cases.push(Mat3::from_diagonal(glam::Vec3::new(1.0, 0.05, 0.05)));
        for f in cases {
            let (u, s, vt) = svd(f);
            let back = u * Mat3::from_diagonal(glam::Vec3::from(s)) * vt;
            let scale = f.to_cols_array().iter().fold(1.0f32, |a, v| a.max(v.abs()));
            assert!(
                (back - f).to_cols_array().iter().all(|d| d.abs() < 2e-4 * scale),
                "{f}: {back}"
            );
            assert!(
                (u.determinant() - 1.0).abs() < 1e-3 && (vt.determinant() - 1.0).abs() < 1e-3,
                "{f}"
            );
            let (_, r, _) = svd_reference(f);
            for k in 0..3 {
                assert!((s[k].abs() - r[k].abs()).abs() < 2e-4 * scale, "{f}: {s:?} vs {r:?}");
            }
        }
    }

    #[test]
    fn the_svd_in_lanes_agrees_with_the_scalar_one_and_ignores_its_neighbours() {
        let mut next = uniform(0x9e37_79b9_u32);
        let cases: Vec<Mat3> = (0..LANES * 50)
            .map(|k| {
                let scale = [0.03, 0.3, 1.0][k % 3];
                Mat3::from_rotation_z(next() * 3.0)
                    * (Mat3::IDENTITY
                        + Mat3::from_cols_array(&std::array::from_fn(|_| next() * scale)))
            })
            .collect();
        for chunk in cases.chunks_exact(LANES) {
            let lanes: [Mat3; LANES] = std::array::from_fn(|l| chunk[l]);
            let together = svd_lanes(&lanes);
            for (l, f) in chunk.iter().enumerate() {
                let (u, s, vt) = svd(*f);
                let (lu, ls, lvt) = together[l];
                let back = lu * Mat3::from_diagonal(glam::Vec3::from(ls)) * lvt;
                assert!((back - *f).to_cols_array().iter().all(|d| d.abs() < 1e-4), "{f}: {back}");
                assert!((0..3).all(|k| (s[k] - ls[k]).abs() < 1e-4), "{s:?} vs {ls:?}");
                assert!((u * vt - lu * lvt).to_cols_array().iter().all(|d| d.abs() < 1e-3));
                // The same matrix among other neighbours gives the same bits.
                let mut alone = [Mat3::IDENTITY; LANES];
                alone[(l + 3) % LANES] = *f;
                let again = svd_lanes(&alone)[(l + 3) % LANES];
                assert_eq!(again, together[l]);
            }
        }
    }

    #[test]
    fn the_update_in_lanes_agrees_with_the_scalar_one() {
        let dough = Material::dough();
        let mut next = uniform(0x2545_f491_u32);
        for round in 0..40 {
            // Mostly elastic near identity, some far past yield, one singular.
            let scale = [0.005, 0.05, 0.5][round % 3];
            let mut f: [Mat3; LANES] = std::array::from_fn(|_| {
                Mat3::from_rotation_x(next())
                    * (Mat3::IDENTITY
                        + Mat3::from_cols_array(&std::array::from_fn(|_| next() * scale)))
            });
            if round == 7 {
                f[3] = Mat3::from_diagonal(glam::Vec3::new(1.0, 0.0, 0.0));
            }
            let lanes = dough.update_lanes(&f);
            for l in 0..LANES {
                let (fs, ss) = dough.update(f[l]);
                let (fl, sl) = lanes[l];
                assert!(
                    (fs - fl).to_cols_array().iter().all(|d| d.abs() < 2e-4),
                    "{}: {fs} vs {fl}",
                    f[l]
                );
                assert!(
                    (ss - sl).to_cols_array().iter().all(|d| d.abs() < 20.0),
                    "{}: {ss} vs {sl}",
                    f[l]
                );
            }
        }
    }

    #[test]
    fn svd_rebuilds_the_matrix_with_rotations() {
        let f = Mat3::from_cols_array(&[1.1, 0.2, -0.1, 0.05, 0.9, 0.3, 0.0, -0.2, 1.2]);
        let (u, s, vt) = svd(f);
        let back = u * Mat3::from_diagonal(glam::Vec3::from(s)) * vt;
        assert!((back - f).to_cols_array().iter().all(|d| d.abs() < 1e-5), "{back} vs {f}");
        assert!((u.determinant() - 1.0).abs() < 1e-5 && (vt.determinant() - 1.0).abs() < 1e-5);
    }

    #[test]
    fn the_one_svd_update_matches_the_separate_steps() {
        let dough = Material::dough();
        let f = Mat3::from_cols_array(&[1.02, 0.01, 0.0, 0.03, 0.97, 0.01, 0.0, 0.02, 1.01]);
        let (projected, stress) = dough.update(f);
        let expected = dough.plastic_projection(f);
        assert!((projected - expected).to_cols_array().iter().all(|d| d.abs() < 1e-5));
        let direct = dough.kirchhoff(projected);
        assert!(
            (stress - direct).to_cols_array().iter().all(|d| d.abs() < 1.0),
            "{stress} vs {direct}"
        );
    }

    #[test]
    fn an_undeformed_solid_has_no_stress_and_yield_caps_the_shear() {
        let dough = Material::dough();
        assert!(dough.kirchhoff(Mat3::IDENTITY).to_cols_array().iter().all(|v| v.abs() < 1e-3));
        // A large shear is pulled back to the yield surface: its Hencky deviator shrinks.
        let sheared = Mat3::from_cols_array(&[1.0, 0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 1.0]);
        let projected = dough.plastic_projection(sheared);
        let (_, s, _) = svd(projected);
        let eps = s.map(|v| v.ln());
        let mean = eps.iter().sum::<f32>() / 3.0;
        let dev = eps.map(|e| e - mean);
        let norm = dev.iter().map(|d| d * d).sum::<f32>().sqrt();
        let (mu, _) = dough.lame();
        assert!((norm - 2000.0 / (2.0 * mu)).abs() < 1e-4, "{norm}");
    }
}
