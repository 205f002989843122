//! Where artifacts' bytes live (tool meshes, renders, designs, transcripts): behind one
//! trait, so a fleet can put them in an object store; the local filesystem by default.
//! The store's `artifacts` table records each one's name, media type, location and size.

use std::path::{Component, Path, PathBuf};

use crate::{StoreError, StoreResult};

/// Bytes kept under a job and a name, read back by the location `put` returned.
pub trait ArtifactStore: Send + Sync + std::fmt::Debug {
    /// Keep `bytes` whole (a reader never sees part of them); the location to record.
    fn put(&self, job_id: i64, name: &str, bytes: &[u8]) -> StoreResult<String>;
    fn get(&self, location: &str) -> StoreResult<Vec<u8>>;
}

/// Artifacts as files: `ROOT/job-J/NAME`.
#[derive(Debug, Clone)]
pub struct LocalArtifacts {
    pub root: PathBuf,
}

impl LocalArtifacts {
    pub fn new(root: impl Into<PathBuf>) -> LocalArtifacts {
        LocalArtifacts { root: root.into() }
    }
}

/// A name is a relative path of plain parts (`renders/iso.png`): no `..`, no root.
fn check_name(name: &str) -> StoreResult<()> {
    let path = Path::new(name);
    let plain = !name.is_empty() && path.components().all(|c| matches!(c, Component::Normal(_)));
    if plain {
        Ok(())
    } else {
        Err(StoreError::Invalid(format!(
            "artifact name '{name}': must be a relative path without '..'"
        )))
    }
}

impl ArtifactStore for LocalArtifacts {
    fn put(&self, job_id: i64, name: &str, bytes: &[u8]) -> StoreResult<String> {
        check_name(name)?;
        let path = self.root.join(format!("job-{job_id}")).join(name);
        let io =
            |e: std::io::Error| StoreError::Invalid(format!("writing {}: {e}", path.display()));
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        let tmp = path.with_file_name(format!(".{file}.partial"));
        std::fs::write(&tmp, bytes).map_err(io)?;
        std::fs::rename(&tmp, &path).map_err(io)?;
        Ok(path.display().to_string())
    }

    fn get(&self, location: &str) -> StoreResult<Vec<u8>> {
        // Only what lies under the root is served.
        let path = Path::new(location);
        let inside = path.starts_with(&self.root)
            && path.components().all(|c| !matches!(c, Component::ParentDir));
        if !inside {
            return Err(StoreError::Invalid(format!(
                "artifact location '{location}' is not under {}",
                self.root.display()
            )));
        }
        std::fs::read(path).map_err(|e| StoreError::Invalid(format!("reading {location}: {e}")))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn artifacts_are_kept_whole_and_only_under_the_root() {
        let dir = tempfile::tempdir().unwrap();
        let a = LocalArtifacts::new(dir.path());
        let at = a.put(3, "renders/iso.png", b"png").unwrap();
        assert!(at.ends_with("job-3/renders/iso.png"), "{at}");
        assert_eq!(a.get(&at).unwrap(), b"png");
        let again = a.put(3, "renders/iso.png", b"new").unwrap();
        assert_eq!(a.get(&again).unwrap(), b"new");
        assert!(!dir.path().join("job-3/renders/.iso.png.partial").exists());
        for bad in ["../x", "/etc/passwd", "", "a/../../b"] {
            let e = a.put(3, bad, b"").unwrap_err().to_string();
            assert!(e.contains("must be a relative path"), "{bad}: {e}");
        }
        assert!(a.get("/etc/passwd").is_err());
        let sneaky = format!("{}/../x", dir.path().display());
        assert!(a.get(&sneaky).is_err());
    }
}
