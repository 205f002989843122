//! The geometry kernel: triangle meshes, watertight primitives, the paper's editing API,
//! a narrow-band CSG grid with surface extraction and simplification, mesh checks, mesh IO
//! and convex decomposition. Synchronous and free of IO beyond reading and writing files.

pub mod check;
pub mod decompose;
pub mod grid;
pub mod io;
pub mod memo;
pub mod mesh;
pub mod primitives;
mod surface;
mod voxelize;

pub use check::{
    MassProperties, Topology, folded_edges, mass_properties, topology, wall_thickness,
};
pub use decompose::{
    DecompositionParams, clip_convex, clip_half_space, convex_decomposition,
    convex_decomposition_cached, convex_hull, convex_hull_within, in_convex_pieces,
    subtract_convex,
};
pub use glam;
pub use grid::{Axis, Field, Grid};
pub use memo::Memo;
pub use mesh::{Aabb, Mesh, align_rotation, rotation_from_euler_degrees};
pub use primitives::{COLLISION_SEGMENTS, Primitive};

/// Errors of the geometry kernel.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    #[error("cannot read {format} mesh: {reason}")]
    Import { format: &'static str, reason: String },
    #[error("unknown mesh format for {0}: expected .obj, .stl or .glb")]
    UnknownFormat(String),
    #[error("{0}: {1}")]
    Io(String, #[source] std::io::Error),
}

pub type GeometryResult<T> = Result<T, GeometryError>;
