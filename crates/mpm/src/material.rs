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

/// Singular value decomposition f = U diag(sigma) V^T with proper rotations U and V.
pub fn svd(f: Mat3) -> (Mat3, [f32; 3], Mat3) {
    let m = Matrix3::from_column_slice(&f.to_cols_array());
    let s = m.svd(true, true);
    let (Some(u), Some(vt)) = (s.u, s.v_t) else {
        return (Mat3::IDENTITY, [1.0; 3], Mat3::IDENTITY);
    };
    let mut u = Mat3::from_cols_slice(u.as_slice());
    let mut vt = Mat3::from_cols_slice(vt.as_slice());
    let mut sigma = [s.singular_values[0], s.singular_values[1], s.singular_values[2]];
    // Keep both factors rotations: move a reflection into the smallest singular value.
    if u.determinant() < 0.0 {
        u.z_axis = -u.z_axis;
        sigma[2] = -sigma[2];
    }
    if vt.determinant() < 0.0 {
        vt = Mat3::from_cols(
            vt.x_axis * glam::Vec3::new(1.0, 1.0, -1.0),
            vt.y_axis * glam::Vec3::new(1.0, 1.0, -1.0),
            vt.z_axis * glam::Vec3::new(1.0, 1.0, -1.0),
        );
        sigma[2] = -sigma[2];
    }
    (u, sigma, vt)
}

#[cfg(test)]
mod tests {
    use super::*;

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
