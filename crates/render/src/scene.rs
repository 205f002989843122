//! What a picture shows: coloured meshes at poses, particle clouds, and whether to draw the
//! measuring grid. Plain data, built by the tool and sim adapters or by hand.

use std::sync::Arc;

use geometry::{Aabb, Mesh};
use glam::{DAffine3, DVec3, Vec3};

/// An sRGB colour, as a person would pick it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Colour(pub [u8; 3]);

impl Colour {
    /// The background of every picture.
    pub const BACKGROUND: Colour = Colour([236, 238, 242]);
    /// The ground plane or backdrop under the grid lines.
    pub const GRID_PLANE: Colour = Colour([214, 212, 206]);
    /// A tool's body.
    pub const TOOL: Colour = Colour(tool::export::BODY_SRGB);
    /// The part of a tool the gripper holds.
    pub const GRASPABLE: Colour = Colour(tool::export::GRASPABLE_SRGB);
    pub const ROBOT: Colour = Colour([196, 198, 204]);
    pub const FIXED_OBJECT: Colour = Colour([150, 140, 128]);
    pub const DOUGH: Colour = Colour([226, 190, 130]);
    pub const WATER: Colour = Colour([60, 130, 225]);
    /// Free objects in a scene, in turn.
    pub const OBJECTS: [Colour; 4] = [
        Colour([200, 60, 60]),
        Colour([70, 160, 90]),
        Colour([150, 90, 180]),
        Colour([40, 160, 170]),
    ];

    /// Linear RGB in 0..1, what the shaders light.
    pub fn linear(self) -> [f32; 3] {
        self.0.map(|c| {
            let c = f32::from(c) / 255.0;
            if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
        })
    }
}

/// One rigid thing in a picture.
#[derive(Debug, Clone)]
pub struct Object {
    pub name: String,
    /// Shared, so that the frames of a rollout do not copy the meshes.
    pub mesh: Arc<Mesh>,
    /// Where the mesh's frame is in the world.
    pub pose: DAffine3,
    pub colour: Colour,
}

impl Object {
    pub fn new(name: impl Into<String>, mesh: Arc<Mesh>, pose: DAffine3, colour: Colour) -> Object {
        Object { name: name.into(), mesh, pose, colour }
    }

    /// World-space bounding box.
    pub fn aabb(&self) -> Aabb {
        let points: Vec<DVec3> =
            self.mesh.vertices.iter().map(|v| self.pose.transform_point3(*v)).collect();
        Aabb::from_points(&points)
    }
}

/// A cloud of equal spheres (dough, water).
#[derive(Debug, Clone)]
pub struct Particles {
    pub name: String,
    pub positions: Vec<Vec3>,
    pub radius: f32,
    pub colour: Colour,
}

impl Particles {
    pub fn aabb(&self) -> Aabb {
        if self.positions.is_empty() {
            return Aabb::EMPTY;
        }
        let points: Vec<DVec3> = self.positions.iter().map(|p| p.as_dvec3()).collect();
        let b = Aabb::from_points(&points);
        let r = DVec3::splat(f64::from(self.radius));
        Aabb::new(b.min - r, b.max + r)
    }
}

/// Everything one picture shows.
#[derive(Debug, Clone)]
pub struct Scene {
    pub objects: Vec<Object>,
    pub particles: Vec<Particles>,
    /// Draw the measuring grid: on the ground (z = 0) for the top and iso views, on a
    /// backdrop behind the scene for the front and side views.
    pub grid: bool,
}

impl Default for Scene {
    fn default() -> Self {
        Scene { objects: Vec::new(), particles: Vec::new(), grid: true }
    }
}

impl Scene {
    /// World-space bounds of every object and particle.
    pub fn aabb(&self) -> Aabb {
        let objects = self.objects.iter().map(Object::aabb);
        let particles = self.particles.iter().map(Particles::aabb);
        objects.chain(particles).fold(Aabb::EMPTY, |a, b| a.union(&b))
    }

    /// Triangles drawn.
    pub fn face_count(&self) -> usize {
        self.objects.iter().map(|o| o.mesh.face_count()).sum()
    }

    pub fn particle_count(&self) -> usize {
        self.particles.iter().map(|p| p.positions.len()).sum()
    }
}
