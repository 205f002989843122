//! A task as data (T, S0, M): the goal in words, the affordances a tool needs, the
//! initial scene (with procedural assets by name and a slot where the tool appears) and the
//! metric; parsed with errors that name the field and the rule, and the nine built in.

use std::collections::BTreeMap;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};
use sim::scene::{ObjectSpec, SceneSpec, ShapeSpec};

use crate::assets::{Asset, AssetSpec};
use crate::metric::{Cavities, MetricSpec};

/// How much coarser than a task's own MPM grid a search may run: 1 (as written) to 4.
pub const COARSE: std::ops::RangeInclusive<f64> = 1.0..=4.0;

/// The factor if it is within [`COARSE`], else the rule it breaks: the one check that the
/// CLI flags and the job options make before [`TaskSpec::coarsened`].
pub fn check_coarse(factor: f64) -> Result<f64, String> {
    if COARSE.contains(&factor) {
        Ok(factor)
    } else {
        Err(format!("must be within [{}, {}], got {factor}", COARSE.start(), COARSE.end()))
    }
}

/// What a tool must offer for a task: the offline designer reads these.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Affordance {
    /// Reach past the arm's workspace and pull something back (a rake, a hook).
    LongReach,
    /// A flat face to press with.
    FlatPress,
    /// A thin edge to cut with.
    ThinBlade,
    /// A bowl on a handle to carry liquid.
    Scoop,
    /// A cone with a spout to pour through.
    Funnel,
    /// A thin key that fits a slot.
    SlotInsert,
    /// Lifts an object by a lip or rim.
    LiftingLip,
    /// A stand with a slot that holds a flat object upright.
    SlottedStand,
    /// A hollow shape to press material into.
    Mould,
}

/// Where the designed tool appears in the scene, and its physical properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolSlot {
    /// Where the tool's frame origin is placed, m.
    pub spawn: [f64; 3],
    /// Extrinsic XYZ, degrees.
    #[serde(default)]
    pub euler: [f64; 3],
    #[serde(default = "tool_mass")]
    pub mass: f64,
    #[serde(default = "tool_friction")]
    pub friction: f64,
}

fn tool_mass() -> f64 {
    0.05
}

fn tool_friction() -> f64 {
    1.0
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// A task file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    pub name: String,
    /// The goal in words (T).
    pub goal: String,
    pub affordances: Vec<Affordance>,
    /// The initial scene (S0). A mesh object named `asset:NAME` is the asset `NAME`.
    pub scene: SceneSpec,
    #[serde(default)]
    pub assets: BTreeMap<String, AssetSpec>,
    pub tool: ToolSlot,
    /// The metric (M).
    pub metric: MetricSpec,
    /// Seconds the scene runs on after the plan's last action before the metric reads it
    /// (water poured into a funnel is still on its way into the bottle), within [0, 30].
    #[serde(default, skip_serializing_if = "is_zero")]
    pub settle: f64,
    /// Where this scene departs from the reference's, and why.
    #[serde(default)]
    pub notes: String,
}

/// A bad task file: where, and what rule it broke.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {rule}")]
pub struct TaskError {
    pub path: String,
    pub rule: String,
}

/// The object name the designed tool takes in a task's scene.
pub const TOOL: &str = "tool";

/// The nine tasks of the paper, in its order.
pub const BUILTIN: [&str; 9] = [
    "reach",
    "hold_phone",
    "lift_bowl",
    "lift_piggy",
    "dough_calabash",
    "flatten_dough",
    "cut_dough",
    "fill_bottle",
    "transport_water",
];

const BUILTIN_FILES: [&str; 9] = [
    include_str!("../../../assets/tasks/reach.json"),
    include_str!("../../../assets/tasks/hold_phone.json"),
    include_str!("../../../assets/tasks/lift_bowl.json"),
    include_str!("../../../assets/tasks/lift_piggy.json"),
    include_str!("../../../assets/tasks/dough_calabash.json"),
    include_str!("../../../assets/tasks/flatten_dough.json"),
    include_str!("../../../assets/tasks/cut_dough.json"),
    include_str!("../../../assets/tasks/fill_bottle.json"),
    include_str!("../../../assets/tasks/transport_water.json"),
];

impl TaskSpec {
    /// Parse and check a task file.
    pub fn from_json(text: &str) -> Result<TaskSpec, TaskError> {
        let task: TaskSpec = serde_json::from_str(text)
            .map_err(|e| TaskError { path: "task".into(), rule: e.to_string() })?;
        task.validate()?;
        Ok(task)
    }

    /// One of the nine built-in tasks, by name.
    pub fn builtin(name: &str) -> Result<TaskSpec, TaskError> {
        let Some(i) = BUILTIN.iter().position(|n| *n == name) else {
            return Err(TaskError {
                path: "task".into(),
                rule: format!("no built-in task '{name}'; the tasks are {}", BUILTIN.join(", ")),
            });
        };
        TaskSpec::from_json(BUILTIN_FILES[i])
    }

    /// Every rule a task file must keep, beyond its JSON shape.
    pub fn validate(&self) -> Result<(), TaskError> {
        let err = |path: &str, rule: String| Err(TaskError { path: path.into(), rule });
        if self.name.trim().is_empty() {
            return err("name", "must not be empty".into());
        }
        if !(0.0..=30.0).contains(&self.settle) {
            return err("settle", format!("must be within [0, 30] s, got {}", self.settle));
        }
        if self.goal.trim().is_empty() {
            return err("goal", "must say what the robot should achieve".into());
        }
        if self.affordances.is_empty() {
            return err("affordances", "must name at least one".into());
        }
        self.scene
            .validate()
            .map_err(|e| TaskError { path: format!("scene.{}", e.path), rule: e.rule })?;
        if self.scene.robot.is_none() {
            return err("scene.robot", "a task needs the robot".into());
        }
        for (name, asset) in &self.assets {
            asset
                .validate()
                .map_err(|e| TaskError { path: format!("assets.{name}"), rule: e.to_string() })?;
        }
        for (i, o) in self.scene.objects.iter().enumerate() {
            if o.name == TOOL {
                return err(
                    &format!("scene.objects[{i}].name"),
                    format!("'{TOOL}' is the designed tool's name"),
                );
            }
            if let ShapeSpec::Mesh { mesh } = &o.shape {
                let known =
                    mesh.strip_prefix("asset:").is_some_and(|a| self.assets.contains_key(a));
                if !known {
                    return err(
                        &format!("scene.objects[{i}].shape.mesh"),
                        format!("'{mesh}' must be asset:NAME with NAME under assets"),
                    );
                }
            }
        }
        let v = &self.tool;
        if !(v.mass > 0.0 && v.mass <= 5.0) {
            return err("tool.mass", format!("must be within (0, 5] kg, got {}", v.mass));
        }
        if !(v.friction >= 0.0 && v.friction <= 10.0) {
            return err("tool.friction", format!("must be within [0, 10], got {}", v.friction));
        }
        if !v.spawn.iter().chain(&v.euler).all(|x| x.is_finite()) {
            return err("tool", "spawn and euler must be finite".into());
        }
        let object = |name: &str| self.scene.objects.iter().any(|o| o.name == name);
        let needs = |name: &str| -> Result<(), TaskError> {
            if object(name) {
                Ok(())
            } else {
                err("metric", format!("names object '{name}', which the scene does not have"))
            }
        };
        let positive = |field: &str, x: f64| -> Result<(), TaskError> {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                err(&format!("metric.{field}"), format!("must be positive, got {x}"))
            }
        };
        let has_material = self.scene.mpm.as_ref().is_some_and(|m| !m.bodies.is_empty());
        let material = || -> Result<(), TaskError> {
            if has_material {
                Ok(())
            } else {
                err("metric", "needs dough or water in scene.mpm".into())
            }
        };
        match &self.metric {
            MetricSpec::Reach { object, .. }
            | MetricSpec::Upright { object }
            | MetricSpec::Height { object, .. } => needs(object)?,
            MetricSpec::Lift { object, rise, .. } => {
                needs(object)?;
                positive("rise", *rise)?;
            }
            MetricSpec::Flatten { target, quantile } => {
                material()?;
                positive("target", *target)?;
                if !(0.5..=1.0).contains(quantile) {
                    return err(
                        "metric.quantile",
                        format!("must be within [0.5, 1], got {quantile}"),
                    );
                }
            }
            MetricSpec::Cut { gap, balance, cell } => {
                material()?;
                positive("gap", *gap)?;
                positive("cell", *cell)?;
                if !(0.0..1.0).contains(balance) {
                    return err("metric.balance", format!("must be within [0, 1), got {balance}"));
                }
            }
            MetricSpec::Silhouette { lower, upper, spacing, cell } => {
                material()?;
                for (f, x) in
                    [("lower", lower), ("upper", upper), ("spacing", spacing), ("cell", cell)]
                {
                    positive(f, *x)?;
                }
            }
            MetricSpec::Inside { container } | MetricSpec::Filled { container } => {
                material()?;
                needs(container)?;
                if self.container_asset(container).and_then(|a| a.cavity.clone()).is_none() {
                    return err(
                        "metric.container",
                        format!("'{container}' must be an asset with a cavity"),
                    );
                }
            }
        }
        Ok(())
    }

    /// The asset a scene object is made of, built.
    fn container_asset(&self, object: &str) -> Option<std::sync::Arc<Asset>> {
        let o = self.scene.objects.iter().find(|o| o.name == object)?;
        let ShapeSpec::Mesh { mesh } = &o.shape else { return None };
        self.assets.get(mesh.strip_prefix("asset:")?)?.build_cached().ok()
    }

    /// The task with its MPM grid `factor` times coarser (cell and particle spacing both
    /// grow, so there are about factor^3 fewer particles): cheaper rollouts for the search,
    /// whose best candidates are then scored on the task as written. A factor from a user
    /// goes through [`check_coarse`] first; this clamps what it is given.
    pub fn coarsened(&self, factor: f64) -> TaskSpec {
        let mut task = self.clone();
        // The particle fluid's water keeps its particle size: it is what lets it through a
        // bore, and the fluid costs no grid to coarsen.
        if let Some(m) = &mut task.scene.mpm
            && m.solver == sim::MaterialSolver::Mpm
        {
            m.dx = (m.dx * factor.max(1.0)).min(0.05);
        }
        task
    }

    /// The mesh behind a mesh name in the scene (`asset:NAME`), built.
    pub fn mesh(&self, name: &str) -> Option<geometry::Mesh> {
        self.assets.get(name.strip_prefix("asset:")?)?.build_cached().ok().map(|a| a.mesh.clone())
    }

    /// [`TaskSpec::mesh`] with the convex pieces the asset collides as, where it knows them.
    pub fn scene_mesh(&self, name: &str) -> Option<sim::SceneMesh> {
        let asset = self.assets.get(name.strip_prefix("asset:")?)?.build_cached().ok()?;
        Some(sim::SceneMesh { mesh: asset.mesh.clone(), hulls: asset.hulls.clone() })
    }

    /// The scene with the tool added as the mesh object [`TOOL`] (its mesh comes from the
    /// caller's mesh provider under that name), held at `grip` (in the tool's frame: its
    /// handle) when given. It stands where `placed` says (the design's placement, position
    /// and extrinsic XYZ degrees), or at the task's slot.
    pub fn scene_with_tool(
        &self,
        grip: Option<[f64; 3]>,
        placed: Option<([f64; 3], [f64; 3])>,
    ) -> SceneSpec {
        let mut scene = self.scene.clone();
        let (pos, euler) = placed.unwrap_or((self.tool.spawn, self.tool.euler));
        scene.objects.push(ObjectSpec {
            name: TOOL.into(),
            shape: ShapeSpec::Mesh { mesh: TOOL.into() },
            pos,
            euler,
            fixed: false,
            mass: self.tool.mass,
            friction: self.tool.friction,
            grip,
        });
        scene
    }

    /// The cavity of the container the metric counts in (if it has one) at the given final
    /// poses. Only that asset is built: scoring runs after every rollout.
    pub fn cavities(
        &self,
        final_poses: &BTreeMap<String, sim::rollout::PoseRecord>,
    ) -> TaskCavities {
        match &self.metric {
            MetricSpec::Inside { container } | MetricSpec::Filled { container } => {
                self.cavities_of(&[container.as_str()], final_poses)
            }
            MetricSpec::Lift { forbidden, .. } => {
                let names: Vec<&str> = forbidden
                    .iter()
                    .map(|f| f.split_once(':').map_or(f.as_str(), |x| x.0))
                    .collect();
                self.cavities_of(&names, final_poses)
            }
            _ => TaskCavities { placed: BTreeMap::new() },
        }
    }

    /// The cavities of the named containers at the given poses (objects that are not
    /// containers, or have no pose, are left out).
    pub fn cavities_of(
        &self,
        names: &[&str],
        poses: &BTreeMap<String, sim::rollout::PoseRecord>,
    ) -> TaskCavities {
        let mut placed = BTreeMap::new();
        for &name in names {
            let Some(cavity) = self.container_asset(name).and_then(|a| a.cavity.clone()) else {
                continue;
            };
            let Some(pose) = poses.get(name) else { continue };
            let rotation = DQuat::from_array(pose.quat).normalize();
            placed.insert(name.to_string(), (DVec3::from(pose.pos), rotation, cavity));
        }
        TaskCavities { placed }
    }
}

/// Container cavities placed in the world.
#[derive(Debug, Clone)]
pub struct TaskCavities {
    placed: BTreeMap<String, (DVec3, DQuat, crate::assets::Cavity)>,
}

impl Cavities for TaskCavities {
    fn contains(&self, container: &str, p: DVec3) -> Option<bool> {
        let (at, rotation, cavity) = self.placed.get(container)?;
        Some(cavity.contains(rotation.inverse() * (p - *at)))
    }

    fn volume(&self, container: &str) -> Option<f64> {
        self.placed.get(container).map(|(_, _, c)| c.volume())
    }

    fn on_inner_surface(&self, container: &str, local: DVec3) -> Option<bool> {
        let (_, _, cavity) = self.placed.get(container)?;
        Some(cavity.contains_within(local, crate::metric::INNER_SURFACE_TOLERANCE))
    }
}
