//! `robotsmith tool ...`: build a design into printable files, print its schema or parameters.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use geometry::Mesh;
use tool::{BuildOptions, MeshSource, NoMeshSource, ToolDesign};

#[derive(Debug, Clone, clap::Args)]
pub struct BuildArgs {
    /// Grid samples along each axis.
    #[arg(long, default_value_t = 256)]
    pub resolution: usize,
    /// Most triangles in the output mesh.
    #[arg(long, default_value_t = 3000)]
    pub faces: usize,
    /// A folder of meshes for `mesh` parts, named after their prompt
    /// ("metal funnel" -> metal-funnel.obj, .stl or .glb).
    #[arg(long)]
    pub meshes: Option<PathBuf>,
}

impl BuildArgs {
    pub fn options(&self) -> anyhow::Result<BuildOptions> {
        let options = BuildOptions {
            resolution: self.resolution,
            target_faces: self.faces,
            ..BuildOptions::default()
        };
        // The same rules as the library's, with the flag names a user typed.
        options.check().map_err(|e| {
            anyhow::anyhow!(
                "{}",
                e.to_string()
                    .replace("resolution", "--resolution")
                    .replace("target_faces", "--faces")
            )
        })?;
        Ok(options)
    }
}

/// Meshes for `mesh` parts from a folder, one file per prompt.
#[derive(Debug)]
pub struct MeshDir(pub PathBuf);

/// The file stem a prompt maps to: lowercase words joined by '-'.
pub fn prompt_slug(prompt: &str) -> String {
    let lower = prompt.to_lowercase();
    let words: Vec<&str> =
        lower.split(|c: char| !c.is_ascii_alphanumeric()).filter(|w| !w.is_empty()).collect();
    words.join("-")
}

impl MeshSource for MeshDir {
    fn mesh_for(&self, prompt: &str) -> Result<Mesh, String> {
        let slug = prompt_slug(prompt);
        for ext in ["obj", "stl", "glb"] {
            let path = self.0.join(format!("{slug}.{ext}"));
            if path.is_file() {
                return geometry::io::load(&path).map_err(|e| e.to_string());
            }
        }
        Err(format!(
            "no mesh for the prompt '{prompt}' in {} (looked for {slug}.obj, .stl, .glb)",
            self.0.display()
        ))
    }
}

pub fn read_design(path: &Path) -> anyhow::Result<ToolDesign> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("failed to read {}", path.display()))?;
    ToolDesign::from_json(&text)
        .map_err(|e| anyhow::anyhow!("{} is not a valid tool design:\n{e}", path.display()))
}

pub fn build(design_path: &Path, out: &Path, args: &BuildArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let design = read_design(design_path)?;
    let source: Box<dyn MeshSource> = match &args.meshes {
        Some(dir) => Box::new(MeshDir(dir.clone())),
        None => Box::new(NoMeshSource),
    };
    let built = tool::build(&design, source.as_ref(), &options)
        .with_context(|| format!("failed to build {}", design_path.display()))?;
    let problems = built.report.problems();
    if !problems.is_empty() {
        bail!(
            "{} builds into a mesh that cannot be used:\n{}",
            design_path.display(),
            problems.join("\n")
        );
    }
    let mut report = serde_json::to_value(&built.report)?;
    report["design"] = serde_json::Value::String(design_path.display().to_string());
    // The URDF at the build's own density (PLA unless --density says otherwise); a task
    // run writes it at the task's tool mass instead.
    let urdf = tool::export::urdf(&built.report, built.report.mass.mass, "tool.obj");
    let files: [(&str, Vec<u8>); 5] = [
        ("tool.stl", geometry::io::to_stl(&built.mesh)),
        ("tool.obj", geometry::io::to_obj(&built.mesh).into_bytes()),
        ("tool.glb", tool::export::glb(&built)),
        ("tool.urdf", urdf.into_bytes()),
        ("report.json", serde_json::to_vec_pretty(&report)?),
    ];
    std::fs::create_dir_all(out).with_context(|| format!("failed to create {}", out.display()))?;
    // Each file appears whole or not at all: written beside its name, then renamed.
    for (name, bytes) in &files {
        let tmp = out.join(format!(".{name}.partial"));
        std::fs::write(&tmp, bytes)
            .with_context(|| format!("failed to write {}", tmp.display()))?;
        std::fs::rename(&tmp, out.join(name))
            .with_context(|| format!("failed to write {}", out.join(name).display()))?;
    }
    let r = &built.report;
    println!(
        "{}: {} faces, volume {:.3} cm^3, mass {:.1} g (PLA), watertight {}, components {}, wall >= {} mm, {:.2} s",
        r.name,
        r.faces,
        r.mass.volume * 1e6,
        r.mass.mass * 1e3,
        r.topology.watertight,
        r.topology.components,
        r.wall_thickness.map_or("?".into(), |t| format!("{:.1}", t * 1e3)),
        r.timings.total_s(),
    );
    println!("wrote {}", out.display());
    Ok(())
}

pub fn schema() -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(&tool::json_schema())?);
    Ok(())
}

pub fn params(design_path: &Path) -> anyhow::Result<()> {
    let design = read_design(design_path)?;
    for p in design.parameters() {
        println!("{:<48} {:>10.4}  [{:.4}, {:.4}]", p.name, p.value, p.lower, p.upper);
    }
    Ok(())
}
