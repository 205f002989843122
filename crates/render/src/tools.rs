//! Scenes of built tools: the tool's mesh split into its graspable part and the rest, each
//! in its own colour, standing on the ground or placed where its design says.

use std::sync::Arc;

use geometry::Mesh;
use glam::{DAffine3, DQuat, DVec3};
use tool::{BuiltTool, Placement};

use crate::scene::{Colour, Object, Scene};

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

/// The tool's two objects ("graspable" and "body") at `pose`.
pub fn tool_objects(built: &BuiltTool, pose: DAffine3) -> Vec<Object> {
    let (grasp, rest) = split_graspable(built);
    let mut out = Vec::with_capacity(2);
    if !rest.is_empty() {
        out.push(Object::new("tool", Arc::new(rest), pose, Colour::TOOL));
    }
    if !grasp.is_empty() {
        out.push(Object::new("tool:graspable", Arc::new(grasp), pose, Colour::GRASPABLE));
    }
    out
}

/// The tool alone, standing on the ground: centred over the origin with its lowest point
/// at z = 0, in its own frame's orientation.
pub fn tool_scene(built: &BuiltTool) -> Scene {
    let b = built.mesh.aabb();
    let c = b.center();
    let pose = DAffine3::from_translation(DVec3::new(-c.x, -c.y, -b.min.z));
    Scene { objects: tool_objects(built, pose), ..Scene::default() }
}

/// The transform a design's placement gives the tool frame: scale, then rotation (degrees
/// about fixed X, Y, Z), then translation.
pub fn placement_pose(p: &Placement) -> DAffine3 {
    let r: DQuat = geometry::rotation_from_euler_degrees(p.euler);
    DAffine3::from_scale_rotation_translation(DVec3::from(p.scale), r, DVec3::from(p.pos))
}
