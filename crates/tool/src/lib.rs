//! The tool representation: named parts, a declarative CSG assembly over them, and a
//! placement; parsing with path-naming errors, validation, the JSON Schema handed to
//! language models, the optimisable parameters, the build into one mesh, and its exports
//! (GLB, URDF).

pub mod build;
pub mod design;
pub mod export;
pub mod meshes;
pub mod params;
pub mod validate;

pub use build::{
    BuildError, BuildOptions, BuildReport, BuiltTool, MAX_PIECES, MeshSource, NoMeshSource, Solid,
    build,
};
pub use design::{Align, Assembly, Face, Geom, Node, Part, Placement, ToolDesign};
pub use geometry::COLLISION_SEGMENTS;
pub use meshes::MeshLibrary;
pub use params::{PLACEMENT_RANGE, Parameter};
pub use validate::{DesignError, DesignErrors, Rule};

/// The JSON Schema of [`ToolDesign`], generated from the types (for structured output).
pub fn json_schema() -> serde_json::Value {
    serde_json::to_value(schemars::schema_for!(ToolDesign)).unwrap_or_default()
}
