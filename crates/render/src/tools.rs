//! Scenes of built tools: the tool's mesh split into its graspable part and the rest, each
//! in its own colour, standing on the ground or placed where its design says.

use std::sync::Arc;

use glam::{DAffine3, DQuat, DVec3};
use tool::{BuiltTool, Placement};

use crate::scene::{Colour, Object, Scene};

/// The tool's two objects ("graspable" and "body") at `pose`.
pub fn tool_objects(built: &BuiltTool, pose: DAffine3) -> Vec<Object> {
    let (grasp, rest) = tool::export::split_graspable(built);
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
