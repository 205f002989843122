//! Meshes for `mesh` parts fetched once and then read from memory: a [`MeshLibrary`] maps
//! each prompt of a design to its mesh, so the optimiser's many builds of one design (its
//! sizes change, its prompts do not) never call a text-to-3D service again, and a rollout
//! stays a pure function of its inputs.

use std::collections::BTreeMap;
use std::sync::Arc;

use geometry::Mesh;

use crate::{Geom, MeshSource, ToolDesign};

/// Prompt -> mesh, cheap to clone and share across threads.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshLibrary {
    meshes: Arc<BTreeMap<String, Mesh>>,
}

impl MeshLibrary {
    /// The meshes of every `mesh` part of `design`, each prompt asked of `source` once;
    /// `Err` names the part whose mesh could not be made.
    pub fn resolve(design: &ToolDesign, source: &dyn MeshSource) -> Result<MeshLibrary, String> {
        let mut meshes = BTreeMap::new();
        for (i, part) in design.parts.iter().enumerate() {
            if part.geom == Geom::Mesh && !meshes.contains_key(&part.prompt) {
                let mesh = source.mesh_for(&part.prompt).map_err(|e| format!("parts[{i}]: {e}"))?;
                meshes.insert(part.prompt.clone(), mesh);
            }
        }
        Ok(MeshLibrary { meshes: Arc::new(meshes) })
    }

    /// Both libraries' meshes (the same prompt makes the same mesh, so either serves).
    pub fn merged(&self, other: &MeshLibrary) -> MeshLibrary {
        let mut meshes = (*self.meshes).clone();
        for (k, v) in other.meshes.iter() {
            meshes.entry(k.clone()).or_insert_with(|| v.clone());
        }
        MeshLibrary { meshes: Arc::new(meshes) }
    }

    pub fn is_empty(&self) -> bool {
        self.meshes.is_empty()
    }

    pub fn prompts(&self) -> impl Iterator<Item = &str> {
        self.meshes.keys().map(String::as_str)
    }
}

impl MeshSource for MeshLibrary {
    fn mesh_for(&self, prompt: &str) -> Result<Mesh, String> {
        self.meshes.get(prompt).cloned().ok_or_else(|| {
            format!(
                "no mesh was generated for the prompt '{prompt}' (the library holds {} prompts)",
                self.meshes.len()
            )
        })
    }
}
