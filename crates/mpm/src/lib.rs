//! MLS-MPM for dough and water: quadratic B-splines with APIC transfer, corotated
//! elasticity with von Mises plasticity on the Hencky strain (dough), a J-only weakly
//! compressible liquid, and analytic colliders with friction. Written here because no
//! maintained Rust crate does MPM (see ARCHITECTURE.md). Synchronous, f32, deterministic.

pub mod collider;
pub mod material;
pub mod metrics;
pub mod solver;

pub use collider::{Collider, Sdf};
pub use material::Material;
pub use solver::{Domain, MpmError, MpmWorld, ParticleSet};

/// The vector types of the public API (glam 0.33, f32).
pub mod glam_types {
    pub use glam::{Mat3, Vec3};
}
