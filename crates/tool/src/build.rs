//! Building a design into one printable, simulable mesh, with a report of its checks.
//!
//! The assembly is first evaluated into a [`Solid`]: a CSG expression whose leaves are part
//! meshes already moved into place (transforms distribute over unions and differences, so
//! they are applied to the leaves). Attach reads bounding boxes at this stage, which is why a
//! resized part keeps its neighbours touching. Then one grid that fits the whole tool is
//! made, each leaf is voxelised once, the expression is folded over the fields, and the
//! surface is extracted and simplified.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use geometry::glam::{DQuat, DVec3};
use geometry::{Aabb, COLLISION_SEGMENTS, Field, Grid, MassProperties, Mesh, Primitive, Topology};
use serde::{Deserialize, Serialize};

use crate::design::{Align, Geom, Node, Part, ToolDesign};
use crate::params::Parameter;

/// Grid resolutions a build accepts: a field costs 24 bytes a sample, so 512^3 is the most
/// that fits a workstation's memory with room to spare.
pub const RESOLUTIONS: std::ops::RangeInclusive<usize> = 16..=512;
/// Face budgets a build accepts.
pub const FACE_BUDGETS: std::ops::RangeInclusive<usize> = 12..=1_000_000;

/// Density of PLA, the usual printing plastic, kg/m^3.
pub const PLA_DENSITY: f64 = 1240.0;

/// Where the meshes of `mesh` parts come from (a text-to-3D service, a cache, a folder).
pub trait MeshSource {
    /// The mesh for a prompt, in any position and size; the builder centres and scales it.
    fn mesh_for(&self, prompt: &str) -> Result<Mesh, String>;
}

/// No text-to-3D source: designs with `mesh` parts fail to build with a clear reason.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoMeshSource;

impl MeshSource for NoMeshSource {
    fn mesh_for(&self, prompt: &str) -> Result<Mesh, String> {
        Err(format!("no text-to-3D source is configured to make a mesh for the prompt '{prompt}'"))
    }
}

/// How finely to build.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BuildOptions {
    /// Samples along each axis of the grid the tool fits in (the paper uses 256).
    pub resolution: usize,
    /// Most triangles in the output mesh (the paper uses 3000).
    pub target_faces: usize,
    /// Steps around a circle when tessellating round parts.
    pub segments: usize,
    /// Material density for the mass properties, kg/m^3.
    pub density: f64,
}

impl BuildOptions {
    /// Refuse options no build can honour, naming the field and the rule.
    pub fn check(&self) -> Result<(), BuildError> {
        let bad = |field: &'static str, range: String, got: String| {
            Err(BuildError::Options { field, range, got })
        };
        if !RESOLUTIONS.contains(&self.resolution) {
            return bad("resolution", format!("{RESOLUTIONS:?}"), self.resolution.to_string());
        }
        if !FACE_BUDGETS.contains(&self.target_faces) {
            return bad("target_faces", format!("{FACE_BUDGETS:?}"), self.target_faces.to_string());
        }
        if !(8..=1024).contains(&self.segments) {
            return bad("segments", "8..=1024".into(), self.segments.to_string());
        }
        if !(self.density.is_finite() && self.density > 0.0) {
            return bad("density", "(0, inf) kg/m^3".into(), self.density.to_string());
        }
        Ok(())
    }
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions { resolution: 256, target_faces: 3000, segments: 128, density: PLA_DENSITY }
    }
}

/// Why a design could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    #[error("{field} must be within {range}, got {got}")]
    Options { field: &'static str, range: String, got: String },
    #[error("{path}: {reason}")]
    MeshPart { path: String, reason: String },
    #[error("the tool is empty: the assembly removes every part")]
    Empty,
}

/// A CSG expression over placed part meshes.
#[derive(Debug, Clone)]
pub enum Solid {
    /// One part's mesh, with meshes whose hulls are its exact convex pieces where they are
    /// known (boxes, balls, cylinders, cones, tubes; coarse meshes of the same primitive, see
    /// [`COLLISION_SEGMENTS`]); `None` for rings and meshes, which only a decomposition can
    /// follow. They are hulled where they end up: a hull taken before it is moved differs in
    /// the last bits, and the rigid tasks' rollouts are chaotic enough for that to turn
    /// lift_bowl's start from a success into a failure.
    Leaf {
        part: usize,
        mesh: Mesh,
        pieces: Option<Vec<Mesh>>,
    },
    Union(Vec<Solid>),
    Subtract(Box<Solid>, Box<Solid>),
}

impl Solid {
    /// A union with nested unions flattened into it, so that one field box holds them all.
    pub fn union(children: Vec<Solid>) -> Solid {
        let mut flat = Vec::with_capacity(children.len());
        for c in children {
            match c {
                Solid::Union(inner) => flat.extend(inner),
                other => flat.push(other),
            }
        }
        Solid::Union(flat)
    }

    /// The bounding box; for a difference, the box of what is subtracted from (conservative).
    pub fn aabb(&self) -> Aabb {
        match self {
            Solid::Leaf { mesh, .. } => mesh.aabb(),
            Solid::Union(children) => children.iter().fold(Aabb::EMPTY, |b, c| b.union(&c.aabb())),
            Solid::Subtract(base, _) => base.aabb(),
        }
    }

    fn map_leaves(self, f: &dyn Fn(Mesh) -> Mesh) -> Solid {
        match self {
            Solid::Leaf { part, mesh, pieces } => Solid::Leaf {
                part,
                mesh: f(mesh),
                pieces: pieces.map(|ps| ps.into_iter().map(f).collect()),
            },
            Solid::Union(children) => {
                Solid::Union(children.into_iter().map(|c| c.map_leaves(f)).collect())
            }
            Solid::Subtract(a, b) => {
                Solid::Subtract(Box::new(a.map_leaves(f)), Box::new(b.map_leaves(f)))
            }
        }
    }

    fn translated(self, offset: DVec3) -> Solid {
        self.map_leaves(&|m| m.translated(offset))
    }

    /// The convex pieces of the solid, exactly (see [`BuiltTool::hulls`]): each leaf's
    /// known pieces or a decomposition of its mesh, and for a difference each piece of the
    /// base less each piece cut from it. `None` past [`MAX_PIECES`].
    fn convex_pieces(&self) -> Option<Vec<Mesh>> {
        let pieces = match self {
            Solid::Leaf { pieces: Some(pieces), .. } => {
                pieces.iter().filter_map(|p| geometry::convex_hull(&p.vertices)).collect()
            }
            Solid::Leaf { mesh, pieces: None, .. } => {
                geometry::convex_decomposition(mesh, &geometry::DecompositionParams::default())
            }
            Solid::Union(children) => {
                let mut out = Vec::new();
                for c in children {
                    out.extend(c.convex_pieces()?);
                }
                out
            }
            Solid::Subtract(base, minus) => {
                let mut rest = base.convex_pieces()?;
                for cut in minus.convex_pieces()? {
                    rest = rest.iter().flat_map(|p| geometry::subtract_convex(p, &cut)).collect();
                    if rest.len() > MAX_PIECES {
                        return None;
                    }
                }
                rest
            }
        };
        (pieces.len() <= MAX_PIECES).then_some(pieces)
    }

    /// Leaves of one part, where it ends up (the graspable region, for example).
    pub fn leaves_of(&self, part: usize) -> Vec<&Mesh> {
        match self {
            Solid::Leaf { part: p, mesh, .. } => {
                if *p == part {
                    vec![mesh]
                } else {
                    vec![]
                }
            }
            Solid::Union(children) => children.iter().flat_map(|c| c.leaves_of(part)).collect(),
            Solid::Subtract(a, b) => {
                a.leaves_of(part).into_iter().chain(b.leaves_of(part)).collect()
            }
        }
    }

    fn field(&self, grid: &Grid) -> Field {
        match self {
            Solid::Leaf { mesh, .. } => grid.mesh_field(mesh),
            Solid::Union(children) => {
                Field::union_all(children.iter().map(|c| c.field(grid)).collect())
            }
            Solid::Subtract(a, b) => a.field(grid).subtract(&b.field(grid)),
        }
    }
}

/// Wall-clock time of each build stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// Part meshes and the assembly's transforms.
    pub primitives_s: f64,
    /// Meshes into grid fields, and the CSG over them.
    pub voxelise_s: f64,
    /// Surface nets.
    pub extract_s: f64,
    /// Simplification to the face budget.
    pub simplify_s: f64,
    /// Topology, mass properties, wall thickness.
    pub checks_s: f64,
}

impl StageTimings {
    pub fn total_s(&self) -> f64 {
        self.primitives_s + self.voxelise_s + self.extract_s + self.simplify_s + self.checks_s
    }
}

/// What a build produced, as the CLI and the store report it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BuildReport {
    pub name: String,
    pub faces: usize,
    pub vertices: usize,
    pub topology: Topology,
    pub aabb: Aabb,
    pub mass: MassProperties,
    /// Edges where a triangle folds over its neighbour (see `geometry::folded_edges`).
    pub folded_edges: usize,
    /// Estimated thinnest wall, metres (see `geometry::wall_thickness`).
    pub wall_thickness: Option<f64>,
    /// Grid spacing used, metres: the finest detail the build resolves.
    pub grid_spacing: f64,
    pub parameters: Vec<Parameter>,
    pub timings: StageTimings,
    /// Where the gripper holds the tool, in its frame: the centre of the graspable part's
    /// box (see [`BuiltTool::grip`]); the handle frame of the URDF export.
    #[serde(default)]
    pub grip: [f64; 3],
}

impl BuildReport {
    /// What makes the mesh unfit to print or simulate as one rigid tool.
    pub fn problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        let t = &self.topology;
        if !t.watertight {
            out.push(format!(
                "the mesh is not watertight ({} open and {} over-shared edges)",
                t.boundary_edges, t.non_manifold_edges
            ));
        } else if !t.manifold {
            out.push(
                "the mesh has a non-manifold vertex (two parts touch at a single point)".into(),
            );
        }
        if self.folded_edges > 0 {
            out.push(format!("the mesh folds over itself at {} edges", self.folded_edges));
        }
        if t.components != 1 {
            out.push(format!(
                "the tool falls apart into {} separate pieces; parts must touch or overlap",
                t.components
            ));
        }
        out
    }
}

/// At most this many convex pieces for one tool (rapier tests each against what it touches).
pub const MAX_PIECES: usize = 96;

/// A built tool: its mesh in the tool frame (scaled by the placement's scale, not moved or
/// turned by it) and the report.
#[derive(Debug, Clone)]
pub struct BuiltTool {
    pub mesh: Mesh,
    pub solid: Solid,
    /// Index of the graspable part in `design.parts`.
    pub graspable_part: usize,
    pub report: BuildReport,
}

impl BuiltTool {
    /// The convex pieces the tool collides as in the simulator, as assembled: each box,
    /// ball, cylinder and cone part's hull, each tube part's wedges, a decomposition of each
    /// ring and mesh part, and where a part is cut from another, the exact pieces of what is
    /// left. Empty where that would take more than [`MAX_PIECES`]; the simulator then
    /// decomposes the whole mesh. Computed on demand: a build for a picture needs none.
    pub fn hulls(&self) -> Vec<Mesh> {
        self.solid.convex_pieces().unwrap_or_default()
    }

    /// The centre of the graspable part as assembled: where a gripper holds the tool.
    pub fn grip(&self) -> DVec3 {
        grip_of(&self.solid, self.graspable_part)
    }
}

fn grip_of(solid: &Solid, graspable_part: usize) -> DVec3 {
    solid.leaves_of(graspable_part).iter().fold(Aabb::EMPTY, |b, m| b.union(&m.aabb())).center()
}

/// Build a validated design.
pub fn build(
    design: &ToolDesign,
    meshes: &dyn MeshSource,
    options: &BuildOptions,
) -> Result<BuiltTool, BuildError> {
    let t0 = Instant::now();
    let mut eval = Evaluator { design, meshes, options, named: HashMap::new() };
    let mut solid = eval.node("assembly.root", &design.assembly.root)?;
    // The placement's scale is the tool's size, so the printed tool has it; its position
    // and angles are where the scene puts it.
    let scale = DVec3::from(design.placement.scale);
    if scale != DVec3::ONE {
        solid = solid.map_leaves(&|m| m.scaled(scale));
    }
    let primitives = t0.elapsed();

    let t1 = Instant::now();
    let grid = {
        let mut grid = Grid::empty(solid.aabb(), options.resolution);
        grid.field = solid.field(&grid);
        grid
    };
    let voxelise = t1.elapsed();
    if grid.field.occupied() == 0 {
        return Err(BuildError::Empty);
    }

    let t2 = Instant::now();
    let raw = grid.to_mesh(None);
    let extract = t2.elapsed();
    let t3 = Instant::now();
    let mesh = geometry::grid::simplify(raw, options.target_faces);
    let simplify = t3.elapsed();

    let t4 = Instant::now();
    let topology = geometry::topology(&mesh);
    let folded_edges = geometry::folded_edges(&mesh);
    let mass = geometry::mass_properties(&mesh, options.density);
    let wall_thickness = geometry::wall_thickness(&mesh);
    let checks = t4.elapsed();

    let secs = Duration::as_secs_f64;
    let graspable_part = design.parts.iter().position(|p| p.is_graspable).unwrap_or(0);
    let report = BuildReport {
        name: design.name.clone(),
        faces: mesh.face_count(),
        vertices: mesh.vertices.len(),
        topology,
        folded_edges,
        aabb: mesh.aabb(),
        mass,
        wall_thickness,
        grid_spacing: grid.spacing,
        parameters: design.parameters(),
        timings: StageTimings {
            primitives_s: secs(&primitives),
            voxelise_s: secs(&voxelise),
            extract_s: secs(&extract),
            simplify_s: secs(&simplify),
            checks_s: secs(&checks),
        },
        grip: grip_of(&solid, graspable_part).to_array(),
    };
    Ok(BuiltTool { mesh, solid, graspable_part, report })
}

struct Evaluator<'a> {
    design: &'a ToolDesign,
    meshes: &'a dyn MeshSource,
    options: &'a BuildOptions,
    /// Named nodes already evaluated; a ref used twice is built once.
    named: HashMap<String, Solid>,
}

impl Evaluator<'_> {
    fn node(&mut self, path: &str, node: &Node) -> Result<Solid, BuildError> {
        Ok(match node {
            Node::Ref(name) => return self.reference(name),
            Node::Move { offset, of } => {
                self.node(&format!("{path}.move.of"), of)?.translated(DVec3::from(*offset))
            }
            Node::Rotate { euler, of } => {
                let r = geometry::rotation_from_euler_degrees(*euler);
                self.node(&format!("{path}.rotate.of"), of)?.map_leaves(&|m| m.rotated(r))
            }
            Node::Rescale { ratio, of } => {
                let ratio = *ratio;
                self.node(&format!("{path}.rescale.of"), of)?.map_leaves(&|m| m.rescaled(ratio))
            }
            Node::RotateToAlign { of } => {
                let solid = self.node(&format!("{path}.rotate_to_align.of"), of)?;
                let b = solid.aabb();
                let r: DQuat = geometry::align_rotation(b.extents());
                let c = b.center();
                solid.map_leaves(&|m| m.translated(-c).rotated(r))
            }
            Node::Union(children) => {
                let mut out = Vec::with_capacity(children.len());
                for (k, c) in children.iter().enumerate() {
                    out.push(self.node(&format!("{path}.union[{k}]"), c)?);
                }
                Solid::union(out)
            }
            Node::Subtract { base, minus } => Solid::Subtract(
                Box::new(self.node(&format!("{path}.subtract.base"), base)?),
                Box::new(self.node(&format!("{path}.subtract.minus"), minus)?),
            ),
            Node::Attach { base, part, face, align, offset, gap } => {
                let base = self.node(&format!("{path}.attach.base"), base)?;
                let part = self.node(&format!("{path}.attach.part"), part)?;
                let (bb, pb) = (base.aabb(), part.aabb());
                let (axis, sign) = face.axis_sign();
                let mut target = pb.center();
                let half = pb.extents()[axis] / 2.0;
                target[axis] =
                    if sign > 0.0 { bb.max[axis] + gap + half } else { bb.min[axis] - gap - half };
                for (k, t) in face.tangent_axes().into_iter().enumerate() {
                    let half = pb.extents()[t] / 2.0;
                    target[t] = offset[k]
                        + match align[k] {
                            Align::Center => bb.center()[t],
                            Align::Min => bb.min[t] + half,
                            Align::Max => bb.max[t] - half,
                        };
                }
                let moved = part.translated(target - pb.center());
                Solid::union(vec![base, moved])
            }
        })
    }

    fn reference(&mut self, name: &str) -> Result<Solid, BuildError> {
        if let Some(i) = self.design.parts.iter().position(|p| p.name == name) {
            return self.part(i, &self.design.parts[i]);
        }
        if let Some(done) = self.named.get(name) {
            return Ok(done.clone());
        }
        // Validation guarantees the name resolves and has no cycle.
        let node = &self.design.assembly.nodes[name];
        let solid = self.node(&format!("assembly.nodes.{name}"), node)?;
        self.named.insert(name.to_string(), solid.clone());
        Ok(solid)
    }

    fn part(&self, index: usize, part: &Part) -> Result<Solid, BuildError> {
        let p = &part.parameters;
        let primitive = match part.geom {
            Geom::Cube => Primitive::Cube { size: [p[0], p[1], p[2]] },
            Geom::Ball => Primitive::Ball { radius: p[0] },
            Geom::Cylinder => Primitive::Cylinder { radius: p[0], height: p[1] },
            Geom::Ring => Primitive::Ring { radius: p[0], thickness: p[1] },
            Geom::Tube => Primitive::Tube { outer_radius: p[0], length: p[1], thickness: p[2] },
            Geom::Cone => Primitive::Cone { bottom_radius: p[0], top_radius: p[1], height: p[2] },
            Geom::Mesh => return self.mesh_part(index, part),
        };
        Ok(Solid::Leaf {
            part: index,
            mesh: primitive.mesh(self.options.segments),
            pieces: primitive.convex_pieces(COLLISION_SEGMENTS),
        })
    }

    /// A text-to-3D mesh, centred and scaled so its bounding box is `[lx, ly, lz]`.
    fn mesh_part(&self, index: usize, part: &Part) -> Result<Solid, BuildError> {
        let path = format!("parts[{index}]");
        let mesh = self
            .meshes
            .mesh_for(&part.prompt)
            .map_err(|reason| BuildError::MeshPart { path: path.clone(), reason })?;
        let b = mesh.aabb();
        let e = b.extents();
        if mesh.is_empty() || e.min_element() <= 0.0 || !e.is_finite() {
            return Err(BuildError::MeshPart {
                path,
                reason: "the generated mesh is flat or empty".into(),
            });
        }
        let target = DVec3::new(part.parameters[0], part.parameters[1], part.parameters[2]);
        Ok(Solid::Leaf {
            part: index,
            mesh: mesh.translated(-b.center()).scaled(target / e),
            pieces: None,
        })
    }
}
