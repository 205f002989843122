//! A simulation scene as data: ground, objects (fixed or free) and the robot.

use serde::{Deserialize, Serialize};

/// The shape of a scene object, sizes in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// Full side lengths.
    Box {
        size: [f64; 3],
    },
    /// Axis along Z.
    Cylinder {
        radius: f64,
        height: f64,
    },
    Ball {
        radius: f64,
    },
    /// A closed triangle mesh (a built tool, a procedural asset), named by `mesh` and handed
    /// to [`crate::World::with_meshes`]; free ones collide through a convex decomposition,
    /// fixed ones through the exact triangles. Its frame is the mesh's own.
    Mesh {
        mesh: String,
    },
}

/// One rigid object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    pub name: String,
    pub shape: ShapeSpec,
    pub pos: [f64; 3],
    /// Degrees, extrinsic XYZ.
    #[serde(default)]
    pub euler: [f64; 3],
    /// A fixed object never moves (a table, a wall, a bottle that is part of the scene).
    #[serde(default)]
    pub fixed: bool,
    /// kg; ignored for fixed objects.
    #[serde(default = "default_mass")]
    pub mass: f64,
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Where in its own frame a gripper should hold it (a tool's handle); grasps are
    /// sought around its centre of mass when this is not given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grip: Option<[f64; 3]>,
}

fn default_mass() -> f64 {
    0.1
}

fn default_friction() -> f64 {
    0.8
}

/// The robot in the scene: its description and starting configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// A built-in arm ("panda").
    #[serde(default = "default_robot")]
    pub model: String,
    /// Joint angles at the start, radians; the arm's rest pose when absent.
    #[serde(default)]
    pub initial: Option<Vec<f64>>,
    /// Each finger's opening at the start, metres.
    #[serde(default = "default_opening")]
    pub fingers: f64,
}

fn default_robot() -> String {
    "panda".into()
}

fn default_opening() -> f64 {
    0.04
}

/// Dough or water simulated alongside the rigid bodies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpmSpec {
    /// The box the material stays in, metres: the MPM's grid, or where the particle
    /// fluid's water is still in the scene (what leaves it is lost).
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// Grid cell size, metres; particles are `dx / per_cell` apart.
    pub dx: f64,
    /// What steps the material: `mpm` (dough, or a weakly compressible liquid on the
    /// grid) or `sph` (water as a particle fluid).
    #[serde(default)]
    pub solver: MaterialSolver,
    pub bodies: Vec<MpmBodySpec>,
}

/// The solver of a scene's material.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MaterialSolver {
    #[default]
    Mpm,
    Sph,
}

/// A block of material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpmBodySpec {
    /// "dough" or "water".
    pub material: String,
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// Particles per cell along each axis.
    #[serde(default = "two")]
    pub per_cell: usize,
    /// Fill only the upright cylinder inscribed in the box (water in a cup).
    #[serde(default)]
    pub cylinder: bool,
}

fn two() -> usize {
    2
}

/// A whole scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// A ground plane at z = 0.
    #[serde(default = "yes")]
    pub ground: bool,
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    #[serde(default)]
    pub robot: Option<RobotSpec>,
    /// Control and physics step, seconds.
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Physics substeps per step.
    #[serde(default = "one")]
    pub substeps: usize,
    /// Natural frequency of contact springs, Hz (rapier's default is 30).
    #[serde(default = "default_contact_frequency")]
    pub contact_frequency: f64,
    /// Solver substeps inside each physics step (rapier's default is 4).
    #[serde(default = "default_solver_iterations")]
    pub solver_iterations: usize,
    /// Dough and water, coupled both ways to the free objects.
    #[serde(default)]
    pub mpm: Option<MpmSpec>,
}

// Chosen by experiment: the lowest settings at which a 20 N grasp of a 5 cm cube holds
// through a lift and a 0.5 m/s carry (crates/sim/tests/grasp.rs).
fn default_contact_frequency() -> f64 {
    200.0
}

fn default_solver_iterations() -> usize {
    10
}

fn yes() -> bool {
    true
}

fn default_dt() -> f64 {
    0.01
}

fn one() -> usize {
    1
}

/// A scene that cannot be simulated, naming the field and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {rule}")]
pub struct SceneError {
    pub path: String,
    pub rule: String,
}

impl SceneSpec {
    pub fn from_json(text: &str) -> Result<SceneSpec, SceneError> {
        let spec: SceneSpec = serde_json::from_str(text)
            .map_err(|e| SceneError { path: String::new(), rule: e.to_string() })?;
        spec.validate()?;
        Ok(spec)
    }

    pub fn validate(&self) -> Result<(), SceneError> {
        let err = |path: String, rule: String| Err(SceneError { path, rule });
        if !(self.dt.is_finite() && self.dt > 1e-5 && self.dt <= 0.05) {
            return err("dt".into(), format!("must be within (1e-5, 0.05] s, got {}", self.dt));
        }
        if !(1..=100).contains(&self.substeps) {
            return err(
                "substeps".into(),
                format!("must be within 1..=100, got {}", self.substeps),
            );
        }
        if !(self.contact_frequency.is_finite() && (1.0..=2000.0).contains(&self.contact_frequency))
        {
            return err(
                "contact_frequency".into(),
                format!("must be within 1..=2000 Hz, got {}", self.contact_frequency),
            );
        }
        if !(1..=100).contains(&self.solver_iterations) {
            return err(
                "solver_iterations".into(),
                format!("must be within 1..=100, got {}", self.solver_iterations),
            );
        }
        let mut names = std::collections::HashSet::new();
        for (i, o) in self.objects.iter().enumerate() {
            let path = format!("objects[{i}]");
            if o.name.is_empty() || !names.insert(o.name.as_str()) {
                return err(format!("{path}.name"), format!("'{}' is empty or used twice", o.name));
            }
            let sizes: Vec<f64> = match &o.shape {
                ShapeSpec::Box { size } => size.to_vec(),
                ShapeSpec::Cylinder { radius, height } => vec![*radius, *height],
                ShapeSpec::Ball { radius } => vec![*radius],
                ShapeSpec::Mesh { mesh } if mesh.is_empty() => {
                    return err(format!("{path}.shape.mesh"), "names no mesh".into());
                }
                ShapeSpec::Mesh { .. } => vec![],
            };
            if sizes.iter().any(|s| !(s.is_finite() && *s >= 1e-3 && *s <= 10.0)) {
                return err(format!("{path}.shape"), "sizes must be within 1 mm..10 m".into());
            }
            if o.pos.iter().chain(&o.euler).any(|v| !v.is_finite()) {
                return err(format!("{path}.pos"), "pose must be finite".into());
            }
            let has_mass = o.mass.is_finite() && o.mass > 0.0;
            if !o.fixed && !has_mass {
                return err(
                    format!("{path}.mass"),
                    format!("a free object needs a positive mass, got {}", o.mass),
                );
            }
            if !(o.friction.is_finite() && o.friction >= 0.0) {
                return err(
                    format!("{path}.friction"),
                    format!("must be >= 0, got {}", o.friction),
                );
            }
        }
        if let Some(m) = &self.mpm {
            let inside = |p: &[f64; 3]| (0..3).all(|a| p[a] >= m.lo[a] && p[a] <= m.hi[a]);
            if !(m.dx.is_finite() && (0.001..=0.1).contains(&m.dx))
                || (0..3).any(|a| m.hi[a] <= m.lo[a])
            {
                return err("mpm".into(), "needs lo < hi and dx within 1 mm..10 cm".into());
            }
            for (i, b) in m.bodies.iter().enumerate() {
                if b.material != "dough" && b.material != "water" {
                    return err(
                        format!("mpm.bodies[{i}].material"),
                        format!("'{}' is not dough or water", b.material),
                    );
                }
                if m.solver == MaterialSolver::Sph && b.material != "water" {
                    return err(
                        format!("mpm.bodies[{i}].material"),
                        "the sph solver simulates water only; dough needs \"solver\": \"mpm\""
                            .into(),
                    );
                }
                if !inside(&b.lo)
                    || !inside(&b.hi)
                    || (0..3).any(|a| b.hi[a] <= b.lo[a])
                    || !(1..=4).contains(&b.per_cell)
                {
                    return err(
                        format!("mpm.bodies[{i}]"),
                        "needs lo < hi inside the mpm box and 1..=4 particles per cell".into(),
                    );
                }
            }
        }
        if let Some(r) = &self.robot {
            if r.model != "panda" {
                return err(
                    "robot.model".into(),
                    format!("unknown robot '{}'; built in: panda", r.model),
                );
            }
            if let Some(q) = &r.initial
                && (q.len() != 7 || q.iter().any(|v| !v.is_finite()))
            {
                return err("robot.initial".into(), "needs 7 finite joint angles".into());
            }
            if !(0.0..=0.04).contains(&r.fingers) {
                return err("robot.fingers".into(), "each finger opens 0..=0.04 m".into());
            }
        }
        Ok(())
    }
}
