//! `robotsmith render ...`: pictures of a tool from the five named views and a contact
//! sheet, alone or placed in a scene.

use std::path::{Path, PathBuf};

use anyhow::Context;
use render::{Colour, Image, Note, Renderer, Scene, View};

use crate::tool_cmd::{BuildArgs, MeshDir};

#[derive(Debug, Clone, clap::Args)]
pub struct ToolArgs {
    /// The tool design (JSON).
    pub design: PathBuf,
    /// Write front.png, side.png, top.png, iso.png, iso_back.png and sheet.png here.
    #[arg(long)]
    pub out: PathBuf,
    /// Pixels a side of each view.
    #[arg(long, default_value_t = render::DEFAULT_SIZE)]
    pub size: u32,
    #[command(flatten)]
    pub build: BuildArgs,
}

#[derive(Debug, Clone, clap::Args)]
pub struct SceneArgs {
    /// A sim scene file (such as assets/scenes/pick_and_place.scene.json); its mesh objects
    /// name files beside it. A task's scene is drawn by `robotsmith sim task TASK --out
    /// DIR`, with its rollout.
    pub scene: PathBuf,
    /// A tool design to place in the scene, where its placement puts it.
    #[arg(long)]
    pub tool: Option<PathBuf>,
    /// Write the five views and sheet.png here.
    #[arg(long)]
    pub out: PathBuf,
    /// Pixels a side of each view.
    #[arg(long, default_value_t = render::DEFAULT_SIZE)]
    pub size: u32,
    #[command(flatten)]
    pub build: BuildArgs,
}

fn build_tool(design_path: &Path, args: &BuildArgs) -> anyhow::Result<tool::BuiltTool> {
    let options = args.options()?;
    let design = crate::tool_cmd::read_design(design_path)?;
    let built = match &args.meshes {
        Some(dir) => tool::build(&design, &MeshDir(dir.clone()), &options),
        None => tool::build(&design, &tool::NoMeshSource, &options),
    };
    built.with_context(|| format!("failed to build {}", design_path.display()))
}

/// Write `bytes` to `dir/name` whole or not at all.
pub(crate) fn write_file(dir: &Path, name: &str, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = dir.join(format!(".{name}.partial"));
    let path = dir.join(name);
    std::fs::write(&tmp, bytes).with_context(|| format!("failed to write {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("failed to write {}", path.display()))
}

/// Render the five views of `scene` and the contact sheet into `out`.
pub(crate) fn write_views(
    scene: &Scene,
    size: u32,
    notes: &[Note],
    out: &Path,
) -> anyhow::Result<()> {
    let renderer = Renderer::new()?;
    let views = render::render_views(&renderer, scene, size, size)?;
    std::fs::create_dir_all(out).with_context(|| format!("failed to create {}", out.display()))?;
    for (view, image) in &views {
        write_file(out, &format!("{}.png", view.name()), &image.to_png()?)?;
    }
    let tiles: Vec<(String, Image)> =
        views.into_iter().map(|(v, img)| (v.name().to_string(), img)).collect();
    let sheet = render::contact_sheet(&tiles, 3, notes);
    write_file(out, "sheet.png", &sheet.to_png()?)?;
    println!(
        "wrote {} views and sheet.png ({}x{}) to {} on {}",
        View::ALL.len(),
        size,
        size,
        out.display(),
        renderer.adapter()
    );
    Ok(())
}

pub(crate) fn size_note(scene: &Scene) -> Note {
    let e = scene.aabb().extents() * 1e3;
    Note::text(format!("size {:.0} x {:.0} x {:.0} mm", e.x, e.y, e.z))
}

pub(crate) fn grid_note() -> Note {
    Note::text("grid: 1 cm, 10 cm, 1 m")
}

pub fn tool(args: &ToolArgs) -> anyhow::Result<()> {
    let built = build_tool(&args.design, &args.build)?;
    let scene = render::tools::tool_scene(&built);
    let notes = [
        Note::text(built.report.name.clone()),
        size_note(&scene),
        Note::swatch(Colour::GRASPABLE, "graspable part"),
        Note::swatch(Colour::TOOL, "rest of the tool"),
        grid_note(),
    ];
    write_views(&scene, args.size, &notes, &args.out)
}

pub fn scene(args: &SceneArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&args.scene)
        .with_context(|| format!("failed to read {}", args.scene.display()))?;
    let spec = sim::SceneSpec::from_json(&text)
        .map_err(|e| anyhow::anyhow!("{} is not a valid scene: {e}", args.scene.display()))?;
    // Mesh objects name files beside the scene, as `sim run` reads them.
    let base = args.scene.parent().unwrap_or(Path::new(".")).to_path_buf();
    let build = args.build.clone();
    let meshes = move |name: &str| -> Option<geometry::Mesh> {
        let path = base.join(name);
        if path.extension().is_some_and(|e| e == "json") {
            return build_tool(&path, &build).ok().map(|b| b.mesh);
        }
        geometry::io::load(&path).ok()
    };
    let mut template = render::scenes::SceneTemplate::from_spec(&spec, &meshes)?;
    let name = args.scene.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let mut notes = vec![Note::text(name)];
    if let Some(path) = &args.tool {
        let built = build_tool(path, &args.build)?;
        let design = crate::tool_cmd::read_design(path)?;
        let pose = render::tools::placement_pose(&design.placement);
        template = template.with_objects(render::tools::tool_objects(&built, pose));
        notes.push(Note::swatch(Colour::GRASPABLE, "tool: graspable part"));
        notes.push(Note::swatch(Colour::TOOL, "tool: rest"));
    }
    let scene = template.initial();
    notes.push(size_note(&scene));
    notes.push(grid_note());
    write_views(&scene, args.size, &notes, &args.out)
}
