//! Continuum materials: elasto-plastic dough, weakly compressible liquid, elastic solid.

use glam::Mat3;
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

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

    /// Water, weakly compressible: a bulk modulus far below the real one keeps the time
    /// step usable while the density changes by well under a percent in a cup.
    pub fn water() -> Material {
        Material::Liquid { density: 1000.0, bulk_modulus: 2e5 }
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
        let (mu, lambda) = self.lame();
        let (u, sigma, vt) = svd(f_trial);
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

/// Singular value decomposition f = U diag(sigma) V^T with proper rotations U and V, the
/// singular values in decreasing order (the last negative when f mirrors).
///
/// Cyclic Jacobi on the symmetric f^T f gives V and sigma^2; U's first two columns are
/// f v / sigma and the third their cross product, so U is a rotation even where f is
/// nearly singular. A few sweeps reach f32 precision, several times faster than a
/// general SVD; `svd_reference` (nalgebra) checks it in the tests.
pub fn svd(f: Mat3) -> (Mat3, [f32; 3], Mat3) {
    let a = f.transpose() * f;
    let mut m = [[0.0f64; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = f64::from(a.col(j)[i]);
        }
    }
    let mut v = [[1.0f64, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..8 {
        let off = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
        if off < 1e-24 * (m[0][0] * m[0][0] + m[1][1] * m[1][1] + m[2][2] * m[2][2]).max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if m[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // m <- J^T m J, v <- v J, with the rotation J in the (p, q) plane.
            for row in m.iter_mut() {
                let (mkp, mkq) = (row[p], row[q]);
                row[p] = c * mkp - s * mkq;
                row[q] = s * mkp + c * mkq;
            }
            let (mut rp, mut rq) = (m[p], m[q]);
            for (a, b) in rp.iter_mut().zip(rq.iter_mut()) {
                let (x, y) = (*a, *b);
                *a = c * x - s * y;
                *b = s * x + c * y;
            }
            (m[p], m[q]) = (rp, rq);
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    // Eigenvalues of f^T f, largest first, with their eigenvectors (columns of v).
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| m[j][j].total_cmp(&m[i][i]));
    let col = |k: usize| glam::DVec3::new(v[0][k], v[1][k], v[2][k]);
    let (v0, v1) = (col(order[0]), col(order[1]));
    let v2 = v0.cross(v1);
    let fd = glam::DMat3::from_cols_array(&f.to_cols_array().map(f64::from));
    let (a0, a1) = (fd * v0, fd * v1);
    let s0 = a0.length();
    let u0 = if s0 > 1e-20 { a0 / s0 } else { glam::DVec3::X };
    // Gram-Schmidt keeps u1 orthogonal to u0 when the singular values are close.
    let a1 = a1 - u0 * u0.dot(a1);
    let s1 = a1.length();
    let u1 = if s1 > 1e-20 { a1 / s1 } else { u0.any_orthonormal_vector() };
    let u2 = u0.cross(u1);
    let s2 = u2.dot(fd * v2);
    let u = glam::DMat3::from_cols(u0, u1, u2).as_mat3();
    let vt = glam::DMat3::from_cols(v0, v1, v2).transpose().as_mat3();
    (u, [s0 as f32, s1 as f32, s2 as f32], vt)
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

    #[test]
    fn the_fast_svd_agrees_with_nalgebra_on_many_matrices() {
        // A deterministic spread of deformation gradients: near identity, sheared,
        // squashed, nearly singular, mirrored, with repeated singular values.
        let mut state = 0x1234_5678_u32;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state as f32 / u32::MAX as f32 * 2.0 - 1.0
        };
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
