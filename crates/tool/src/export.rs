//! A built tool in the formats other simulators and viewers load: GLB (its graspable part
//! and the rest as two coloured meshes) and URDF (one link with the mesh, its mass and
//! inertia at a given mass, and a fixed `handle` frame where the gripper holds it), beside
//! the STL and OBJ of `geometry::io`.

use std::fmt::Write as _;

use geometry::Mesh;
use geometry::io::{GlbPart, to_glb};
use glam::DVec3;

use crate::build::{BuildReport, BuiltTool};

/// The colours the renders, the GLB and the dashboard give a tool (sRGB): its body, and
/// the part the gripper holds.
pub const BODY_SRGB: [u8; 3] = [84, 128, 186];
pub const GRASPABLE_SRGB: [u8; 3] = [236, 136, 30];

/// The built mesh cut in two: the triangles that belong to the graspable part (what the
/// gripper holds) and the others. A triangle belongs to the part when a point just inside
/// the surface, under its centroid, is inside one of the part's placed meshes.
pub fn split_graspable(built: &BuiltTool) -> (Mesh, Mesh) {
    let leaves = built.solid.leaves_of(built.graspable_part);
    // Half a grid cell: inside the surface, and well within any wall the grid resolves.
    let depth = built.report.grid_spacing * 0.5;
    let boxes: Vec<_> = leaves.iter().map(|m| m.aabb()).collect();
    let mesh = &built.mesh;
    let mut grasp = Vec::new();
    let mut rest = Vec::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let [a, b, c] = mesh.triangle(t);
        let n = (b - a).cross(c - a).normalize_or_zero();
        let p = (a + b + c) / 3.0 - n * depth;
        let inside = leaves.iter().zip(&boxes).any(|(leaf, bb)| {
            (p.cmpge(bb.min) & p.cmple(bb.max)).all() && winding_number(leaf, p) > 0.5
        });
        if inside { grasp.push(*tri) } else { rest.push(*tri) }
    }
    let part = |triangles| Mesh::new(mesh.vertices.clone(), triangles).compacted();
    (part(grasp), part(rest))
}

/// The generalised winding number of a closed mesh about `p` (1 inside, 0 outside), summed
/// from the solid angles of its triangles (Van Oosterom and Strackee).
fn winding_number(mesh: &Mesh, p: DVec3) -> f64 {
    let mut total = 0.0;
    for t in 0..mesh.face_count() {
        let [a, b, c] = mesh.triangle(t).map(|v| v - p);
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let num = a.dot(b.cross(c));
        let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
        total += 2.0 * num.atan2(den);
    }
    total / (4.0 * std::f64::consts::PI)
}

/// The tool as GLB: nodes `body` and `graspable`, coloured as in the renders, Y-up.
pub fn glb(built: &BuiltTool) -> Vec<u8> {
    let (grasp, body) = split_graspable(built);
    to_glb(&[
        GlbPart { name: "body", mesh: &body, srgb: BODY_SRGB },
        GlbPart { name: "graspable", mesh: &grasp, srgb: GRASPABLE_SRGB },
    ])
}

/// The tool as a URDF robot: link `tool` (visual and collision `mesh_file`, in metres in
/// the tool's frame; its inertial at `mass` kg, the mesh's inertia scaled from the build's
/// density to that mass) and link `handle`, fixed at the grip point with the tool's axes.
pub fn urdf(report: &BuildReport, mass: f64, mesh_file: &str) -> String {
    let m = &report.mass;
    let scale = if m.mass > 0.0 { mass / m.mass } else { 1.0 };
    let i = m.inertia.map(|row| row.map(|x| x * scale));
    let c = m.center_of_mass;
    let g = report.grip;
    let [r, gr, b] = BODY_SRGB.map(|c| f64::from(c) / 255.0);
    let (name, file) = (xml_escaped(&report.name), xml_escaped(mesh_file));
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<?xml version="1.0"?>
<!-- {name}, built by robotsmith: metres, kilograms, Z up; {mass} kg over the mesh's volume, {density:.0} kg/m^3 -->
<robot name="{name}">
  <link name="tool">
    <inertial>
      <origin xyz="{cx:.9} {cy:.9} {cz:.9}" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="{ixx:.6e}" ixy="{ixy:.6e}" ixz="{ixz:.6e}" iyy="{iyy:.6e}" iyz="{iyz:.6e}" izz="{izz:.6e}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="{file}"/></geometry>
      <material name="tool"><color rgba="{r:.3} {gr:.3} {b:.3} 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="{file}"/></geometry>
    </collision>
  </link>
  <link name="handle"/>
  <joint name="handle_joint" type="fixed">
    <parent link="tool"/>
    <child link="handle"/>
    <origin xyz="{gx:.9} {gy:.9} {gz:.9}" rpy="0 0 0"/>
  </joint>
</robot>
"#,
        density = if m.volume > 0.0 { mass / m.volume } else { 0.0 },
        cx = c.x,
        cy = c.y,
        cz = c.z,
        ixx = i[0][0],
        ixy = i[0][1],
        ixz = i[0][2],
        iyy = i[1][1],
        iyz = i[1][2],
        izz = i[2][2],
        gx = g[0],
        gy = g[1],
        gz = g[2],
    );
    s
}

fn xml_escaped(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '-' if out.ends_with('-') => out.push_str("&#45;"),
            c if c.is_control() => out.push(' '),
            c => out.push(c),
        }
    }
    out
}
