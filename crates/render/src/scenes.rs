//! Scenes of simulations: a [`SceneTemplate`] made once from a `sim` scene spec (object
//! meshes and colours, the arm, the particle blocks) gives the scene as it starts, and a
//! snapshot of a stepping `sim::World` at any moment, which is what rollout frames are.
//!
//! A rollout run with frames (`sim::rollout::run_actions_recording`) is drawn frame by
//! frame with [`SceneTemplate::frame`].

use std::sync::Arc;

use geometry::{Mesh, Primitive};
use glam::{DAffine3, DQuat, DVec3, Vec3};
use robot::RobotDescription;
use sim::{SceneSpec, ShapeSpec, World};

use crate::scene::{Colour, Object, Particles, Scene};
use crate::{RenderError, RenderResult};

/// Steps around a circle for the scene's round shapes and the arm's capsules.
const SEGMENTS: usize = 32;

#[derive(Debug, Clone)]
struct TemplateObject {
    name: String,
    mesh: Arc<Mesh>,
    colour: Colour,
    pose: DAffine3,
}

#[derive(Debug, Clone)]
struct TemplateBlock {
    name: String,
    radius: f32,
    colour: Colour,
    positions: Vec<Vec3>,
}

/// What a scene spec looks like, without its motion.
#[derive(Debug, Clone)]
pub struct SceneTemplate {
    objects: Vec<TemplateObject>,
    robot: Option<(RobotDescription, Vec<f64>)>,
    blocks: Vec<TemplateBlock>,
    /// Objects added by the caller (a tool), drawn where they were put.
    extra: Vec<Object>,
}

/// The mesh of a scene shape in its own frame; mesh shapes come from `meshes`.
pub fn shape_mesh(shape: &ShapeSpec, meshes: &dyn Fn(&str) -> Option<Mesh>) -> Option<Mesh> {
    Some(match shape {
        ShapeSpec::Box { size } => Primitive::Cube { size: *size }.mesh(SEGMENTS),
        ShapeSpec::Cylinder { radius, height } => {
            Primitive::Cylinder { radius: *radius, height: *height }.mesh(SEGMENTS)
        }
        ShapeSpec::Ball { radius } => Primitive::Ball { radius: *radius }.mesh(SEGMENTS),
        ShapeSpec::Mesh { mesh } => meshes(mesh)?,
    })
}

/// A capsule from `a` to `b` as a cylinder and two balls (overlapping, which is fine for
/// drawing).
fn capsule_mesh(a: DVec3, b: DVec3, radius: f64) -> Mesh {
    let axis = b - a;
    let length = axis.length();
    let mut mesh = Primitive::Ball { radius }.mesh(SEGMENTS / 2).translated(a);
    mesh.append(&Primitive::Ball { radius }.mesh(SEGMENTS / 2).translated(b));
    if length > 1e-9 {
        let r = DQuat::from_rotation_arc(DVec3::Z, axis / length);
        let cylinder = Primitive::Cylinder { radius, height: length }.mesh(SEGMENTS / 2);
        mesh.append(&cylinder.rotated(r).translated((a + b) / 2.0));
    }
    mesh
}

/// The arm at configuration `q`, as its collision capsules (links and hand), one object.
pub fn arm_object(robot: &RobotDescription, q: &[f64]) -> Object {
    let mut mesh = Mesh::new(Vec::new(), Vec::new());
    for c in robot.capsules(q) {
        let (a, b) = (c.segment.a.as_dvec3(), c.segment.b.as_dvec3());
        mesh.append(&capsule_mesh(a, b, f64::from(c.radius)));
    }
    Object::new("robot", Arc::new(mesh), DAffine3::IDENTITY, Colour::ROBOT)
}

impl SceneTemplate {
    /// Read a scene spec: every object's mesh (mesh shapes from `meshes`, by the name in
    /// the spec), the arm and its starting configuration, the dough and water blocks.
    pub fn from_spec(
        spec: &SceneSpec,
        meshes: &dyn Fn(&str) -> Option<Mesh>,
    ) -> RenderResult<SceneTemplate> {
        let mut objects = Vec::with_capacity(spec.objects.len());
        let mut free = 0;
        for (i, o) in spec.objects.iter().enumerate() {
            let mesh = shape_mesh(&o.shape, meshes).ok_or_else(|| {
                RenderError::Scene(format!("objects[{i}].shape.mesh: no mesh for '{}'", o.name))
            })?;
            let colour = if o.fixed {
                Colour::FIXED_OBJECT
            } else {
                free += 1;
                Colour::OBJECTS[(free - 1) % Colour::OBJECTS.len()]
            };
            let pose = robot::pose_from_euler_degrees(DVec3::from(o.pos), o.euler);
            objects.push(TemplateObject {
                name: o.name.clone(),
                mesh: Arc::new(mesh),
                colour,
                pose,
            });
        }
        // The same arm and start as sim::World builds.
        let robot = spec.robot.as_ref().map(|r| {
            let d = RobotDescription::panda();
            let q0 = r.initial.clone().unwrap_or_else(|| d.rest.clone());
            (d, q0)
        });
        let mut blocks = Vec::new();
        if let Some(m) = &spec.mpm {
            let v = |p: [f64; 3]| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
            for (k, b) in m.bodies.iter().enumerate() {
                // The same lattice as the simulation's.
                let material = if b.material == "dough" {
                    mpm::Material::dough()
                } else {
                    mpm::Material::water()
                };
                let set =
                    mpm::ParticleSet::block(material, v(b.lo), v(b.hi), m.dx as f32, b.per_cell);
                let spacing = m.dx as f32 / b.per_cell.max(1) as f32;
                let colour = if b.material == "dough" { Colour::DOUGH } else { Colour::WATER };
                blocks.push(TemplateBlock {
                    name: format!("{}[{k}]", b.material),
                    // Touching spheres, so a block reads as a solid lump.
                    radius: spacing * 0.6,
                    colour,
                    positions: set.x.iter().map(|p| Vec3::new(p.x, p.y, p.z)).collect(),
                });
            }
        }
        Ok(SceneTemplate { objects, robot, blocks, extra: Vec::new() })
    }

    /// Add objects drawn as given in every picture (a tool at its placement).
    pub fn with_objects(mut self, objects: Vec<Object>) -> SceneTemplate {
        self.extra.extend(objects);
        self
    }

    fn scene(
        &self,
        pose: &dyn Fn(&TemplateObject) -> DAffine3,
        q: Option<&[f64]>,
        particles: Vec<Particles>,
    ) -> Scene {
        let mut objects: Vec<Object> = self
            .objects
            .iter()
            .map(|o| Object::new(o.name.clone(), o.mesh.clone(), pose(o), o.colour))
            .collect();
        if let Some((d, q0)) = &self.robot {
            objects.push(arm_object(d, q.unwrap_or(q0)));
        }
        objects.extend(self.extra.iter().cloned());
        Scene { objects, particles, grid: true }
    }

    /// The scene as it starts.
    pub fn initial(&self) -> Scene {
        let particles = self
            .blocks
            .iter()
            .map(|b| Particles {
                name: b.name.clone(),
                positions: b.positions.clone(),
                radius: b.radius,
                colour: b.colour,
            })
            .collect();
        self.scene(&|o| o.pose, None, particles)
    }

    /// The scene as `world` (built from the same spec) has it now: object poses, the arm's
    /// joint angles and the particles.
    pub fn snapshot(&self, world: &World) -> Scene {
        let q = world.arm_positions();
        let q = (!q.is_empty() && q.iter().all(|v| v.is_finite())).then_some(q);
        let particles = match &world.mpm {
            Some(m) => m
                .sets
                .iter()
                .zip(&self.blocks)
                .map(|(set, b)| Particles {
                    name: b.name.clone(),
                    positions: set.x.iter().map(|p| Vec3::new(p.x, p.y, p.z)).collect(),
                    radius: b.radius,
                    colour: b.colour,
                })
                .collect(),
            None => Vec::new(),
        };
        self.scene(&|o| world.object_pose(&o.name).unwrap_or(o.pose), q.as_deref(), particles)
    }

    /// The scene as a recorded rollout frame has it (from a world built from the same spec).
    pub fn frame(&self, frame: &sim::rollout::Frame) -> Scene {
        let q = (!frame.q.is_empty() && frame.q.iter().all(|v| v.is_finite()))
            .then_some(frame.q.as_slice());
        let particles = frame
            .particles
            .iter()
            .zip(&self.blocks)
            .map(|(set, b)| Particles {
                name: b.name.clone(),
                positions: set.iter().map(|p| Vec3::from_array(*p)).collect(),
                radius: b.radius,
                colour: b.colour,
            })
            .collect();
        let pose = |o: &TemplateObject| match frame.poses.get(&o.name) {
            Some(r) => DAffine3::from_rotation_translation(
                DQuat::from_array(r.quat),
                DVec3::from_array(r.pos),
            ),
            None => o.pose,
        };
        self.scene(&pose, q, particles)
    }
}
