//! The materials' solvers. MLS-MPM for dough and water: quadratic B-splines with APIC
//! transfer, corotated elasticity with von Mises plasticity on the Hencky strain (dough), a
//! J-only weakly compressible liquid; a particle fluid (position-based fluids, [`sph`]) for
//! water that must pass narrow bores; and the colliders both meet (analytic shapes and
//! sampled meshes, with friction). The grid is blocked, so its cost follows the material,
//! not the domain. Written here because no maintained Rust crate does MPM, and salva3d's
//! SPH ran 20x too slowly for a search (see ARCHITECTURE.md). Synchronous, f32, and
//! bit-identical on any number of threads.

pub mod collider;
pub mod grid;
pub mod material;
pub mod mesh_sdf;
pub mod metrics;
pub mod solver;
pub mod sph;

pub use collider::{Collider, Sdf, Shape};
pub use material::Material;
pub use mesh_sdf::{MeshSdf, MeshSdfError};
pub use solver::{Domain, MpmError, MpmWorld, ParticleSet, Solver};

/// The vector types of the public API (glam 0.33, f32).
pub mod glam_types {
    pub use glam::{Mat3, Quat, Vec3};
}
