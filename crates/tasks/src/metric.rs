//! Task metrics: each turns what a rollout left behind (object poses, particles, contacts)
//! into a score P in [0, 1] with the parts it was computed from; a trial succeeds when
//! P > 0.8 (TASKS.md).

use std::collections::BTreeMap;

use glam::{DQuat, DVec3, Vec3};
use serde::{Deserialize, Serialize};
use sim::rollout::{ContactEvent, PoseRecord};

/// Score above which a trial counts as a success.
pub const SUCCESS: f64 = 0.8;

/// A task's metric and its parameters, as written in the task file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MetricSpec {
    /// 1 - dist(object, target) / dist(object at start, target), in the ground plane.
    Reach { object: String, target: [f64; 2] },
    /// 1 - |90 deg - tilt| / 90 deg, tilt being the angle of the object's local Z (its
    /// thin axis) from the vertical: 0 lying flat, 90 standing up.
    Upright { object: String },
    /// 1 - max(0, (rise - dz) / rise) for the object's rise dz; 0 if anything touched
    /// one of `forbidden` (contact names such as "bowl:inner").
    Lift {
        object: String,
        rise: f64,
        #[serde(default)]
        forbidden: Vec<String>,
    },
    /// 1 - max(0, (target - h) / target) for the object's final height h (its origin's z),
    /// as the reference's piggy-bank metric.
    Height { object: String, target: f64 },
    /// 1 - max(0, (h - target) / (h0 - target)), h the `quantile` of particle heights
    /// (1 = the highest particle; 0.99 ignores a stray 1 %).
    Flatten { target: f64, quantile: f64 },
    /// Two-means centroids c1, c2: 1 - max(0, (gap - |c1 - c2|) / gap); capped at 0.5
    /// unless the material lies in at least two pieces whose two largest have masses
    /// within `balance` of each other (so that squashing does not pass for cutting), found
    /// on cells of `cell` or of the particles' spacing if that is wider.
    Cut { gap: f64, balance: f64, cell: f64 },
    /// Mean intersection over union of the material's front and side silhouettes with a
    /// calabash: two stacked discs, radii `lower` and `upper`, centres `spacing` apart,
    /// the lower one resting on the ground, on a grid of `cell`.
    Silhouette { lower: f64, upper: f64, spacing: f64, cell: f64 },
    /// Fraction of the material's particles inside the named container's cavity.
    Inside { container: String },
    /// Volume of material in the named container's cavity over the cavity's volume,
    /// clamped to 1.
    Filled { container: String },
}

/// What a metric reads off a finished rollout.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    pub initial_poses: BTreeMap<String, PoseRecord>,
    pub final_poses: BTreeMap<String, PoseRecord>,
    /// Particle positions of every MPM body at the start and at the end.
    pub initial_particles: Vec<Vec<Vec3>>,
    pub final_particles: Vec<Vec<Vec3>>,
    /// Volume each particle stands for, per body.
    pub particle_volumes: Vec<f64>,
    pub contacts: Vec<ContactEvent>,
    /// Set when the simulation failed; the score is then 0.
    pub failure: Option<String>,
}

/// The world-frame cavity of a container at the end of the rollout.
pub trait Cavities {
    /// Whether `p` lies inside `container`'s cavity; `None` when there is no such container.
    fn contains(&self, container: &str, p: DVec3) -> Option<bool>;
    /// The cavity's volume, m^3.
    fn volume(&self, container: &str) -> Option<f64>;
    /// Whether `local` (in `container`'s own frame) lies on its inner surface; `None`
    /// when there is no such container.
    fn on_inner_surface(&self, _container: &str, _local: DVec3) -> Option<bool> {
        None
    }
}

/// How far from the cavity a contact point may be and still be on the inner surface.
pub const INNER_SURFACE_TOLERANCE: f64 = 0.002;

/// No containers.
impl Cavities for () {
    fn contains(&self, _: &str, _: DVec3) -> Option<bool> {
        None
    }
    fn volume(&self, _: &str) -> Option<f64> {
        None
    }
}

/// A score and what it was computed from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Score {
    pub p: f64,
    pub success: bool,
    pub parts: BTreeMap<String, f64>,
    /// Why the score is 0 when the outcome could not be scored (a failure, a missing object).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub reason: String,
}

impl Score {
    fn of(p: f64, parts: &[(&str, f64)]) -> Score {
        let p = if p.is_finite() { p.clamp(0.0, 1.0) } else { 0.0 };
        Score {
            p,
            success: p > SUCCESS,
            parts: parts.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            reason: String::new(),
        }
    }

    fn zero(reason: impl Into<String>) -> Score {
        Score { p: 0.0, success: false, parts: BTreeMap::new(), reason: reason.into() }
    }
}

fn position(poses: &BTreeMap<String, PoseRecord>, name: &str) -> Option<DVec3> {
    poses.get(name).map(|p| DVec3::from(p.pos))
}

fn all_particles(sets: &[Vec<Vec3>]) -> Vec<Vec3> {
    sets.iter().flatten().copied().collect()
}

impl MetricSpec {
    /// Score `outcome`; containers' cavities come from `cavities`.
    pub fn score(&self, outcome: &Outcome, cavities: &dyn Cavities) -> Score {
        if let Some(f) = &outcome.failure {
            return Score::zero(format!("the rollout failed: {f}"));
        }
        let missing = |name: &str| Score::zero(format!("no object named '{name}' in the outcome"));
        match self {
            MetricSpec::Reach { object, target } => {
                let (Some(a), Some(b)) = (
                    position(&outcome.initial_poses, object),
                    position(&outcome.final_poses, object),
                ) else {
                    return missing(object);
                };
                let t = DVec3::new(target[0], target[1], 0.0);
                let flat = |p: DVec3| DVec3::new(p.x, p.y, 0.0);
                let (d0, d) = ((flat(a) - t).length(), (flat(b) - t).length());
                Score::of(1.0 - d / d0.max(1e-9), &[("distance", d), ("initial_distance", d0)])
            }
            MetricSpec::Upright { object } => {
                let Some(pose) = outcome.final_poses.get(object) else { return missing(object) };
                let q = DQuat::from_array(pose.quat).normalize();
                let axis = q * DVec3::Z;
                let tilt = axis.dot(DVec3::Z).abs().clamp(0.0, 1.0).acos().to_degrees();
                Score::of(1.0 - (90.0 - tilt).abs() / 90.0, &[("tilt_deg", tilt)])
            }
            MetricSpec::Lift { object, rise, forbidden } => {
                let (Some(a), Some(b)) = (
                    position(&outcome.initial_poses, object),
                    position(&outcome.final_poses, object),
                ) else {
                    return missing(object);
                };
                let dz = b.z - a.z;
                // "name" forbids any contact with the named thing; "name:inner" only
                // contact with its inner surface.
                let touched = outcome
                    .contacts
                    .iter()
                    .filter(|c| {
                        forbidden.iter().any(|f| match f.split_once(':') {
                            Some((name, "inner")) => {
                                let points = if c.a == name {
                                    &c.on_a
                                } else if c.b == name {
                                    &c.on_b
                                } else {
                                    return false;
                                };
                                points.iter().any(|p| {
                                    cavities.on_inner_surface(name, DVec3::from(*p)) == Some(true)
                                })
                            }
                            _ => *f == c.a || *f == c.b,
                        })
                    })
                    .count();
                let p = if touched > 0 { 0.0 } else { 1.0 - ((rise - dz) / rise).max(0.0) };
                Score::of(p, &[("rise", dz), ("forbidden_contacts", touched as f64)])
            }
            MetricSpec::Height { object, target } => {
                let Some(b) = position(&outcome.final_poses, object) else {
                    return missing(object);
                };
                Score::of(1.0 - ((target - b.z) / target).max(0.0), &[("height", b.z)])
            }
            MetricSpec::Flatten { target, quantile } => {
                let (start, end) = (
                    all_particles(&outcome.initial_particles),
                    all_particles(&outcome.final_particles),
                );
                if start.is_empty() || end.is_empty() {
                    return Score::zero("the task has no material");
                }
                let h0 = f64::from(mpm::metrics::height_quantile(&start, *quantile));
                let h = f64::from(mpm::metrics::height_quantile(&end, *quantile));
                let p = 1.0 - ((h - target) / (h0 - target).max(1e-9)).max(0.0);
                Score::of(p, &[("height", h), ("initial_height", h0)])
            }
            MetricSpec::Cut { gap, balance, cell } => {
                let x = all_particles(&outcome.final_particles);
                if x.is_empty() {
                    return Score::zero("the task has no material");
                }
                let (c1, c2) = mpm::metrics::kmeans2(&x);
                let distance = f64::from((c1 - c2).length());
                // Cells no finer than the particles' spacing: on a coarsened grid, cells of
                // the task's size would leave each particle a piece of its own, and a
                // squashed bar would pass for two even pieces.
                let spacing = outcome.particle_volumes.iter().map(|v| v.cbrt()).fold(0.0, f64::max);
                let pieces = mpm::metrics::pieces(&x, 1.0, cell.max(spacing) as f32);
                let even = match pieces.as_slice() {
                    [a, b, ..] => (b.mass / a.mass.max(1e-12)) >= 1.0 - balance,
                    _ => false,
                };
                let p = 1.0 - ((gap - distance) / gap).max(0.0);
                let p = if even { p } else { p.min(0.5) };
                Score::of(
                    p,
                    &[
                        ("centroid_distance", distance),
                        ("pieces", pieces.len() as f64),
                        ("even_pieces", f64::from(u8::from(even))),
                    ],
                )
            }
            MetricSpec::Silhouette { lower, upper, spacing, cell } => {
                // Each particle with the side of the cube of material it stands for.
                let x: Vec<(Vec3, f64)> = outcome
                    .final_particles
                    .iter()
                    .zip(outcome.particle_volumes.iter().chain(std::iter::repeat(&0.0)))
                    .flat_map(|(set, per)| set.iter().map(move |p| (*p, per.cbrt())))
                    .collect();
                if x.is_empty() {
                    return Score::zero("the task has no material");
                }
                let centre = x.iter().fold(Vec3::ZERO, |a, (p, _)| a + *p) / x.len() as f32;
                let target = |u: f64, z: f64| {
                    let lower_hit = u * u + (z - lower).powi(2) <= lower * lower;
                    let upper_hit = u * u + (z - lower - spacing).powi(2) <= upper * upper;
                    lower_hit || upper_hit
                };
                let front = silhouette_iou(&x, centre, 0, *cell, &target);
                let side = silhouette_iou(&x, centre, 1, *cell, &target);
                Score::of((front + side) / 2.0, &[("iou_front", front), ("iou_side", side)])
            }
            MetricSpec::Inside { container } => {
                let x = all_particles(&outcome.final_particles);
                if x.is_empty() {
                    return Score::zero("the task has no material");
                }
                let mut inside = 0usize;
                for p in &x {
                    match cavities.contains(container, p.as_dvec3()) {
                        Some(true) => inside += 1,
                        Some(false) => {}
                        None => return missing(container),
                    }
                }
                let fraction = inside as f64 / x.len() as f64;
                Score::of(fraction, &[("inside", inside as f64), ("particles", x.len() as f64)])
            }
            MetricSpec::Filled { container } => {
                let Some(capacity) = cavities.volume(container) else { return missing(container) };
                let mut volume = 0.0;
                for (set, per) in outcome.final_particles.iter().zip(&outcome.particle_volumes) {
                    for p in set {
                        match cavities.contains(container, p.as_dvec3()) {
                            Some(true) => volume += per,
                            Some(false) => {}
                            None => return missing(container),
                        }
                    }
                }
                Score::of(volume / capacity, &[("volume", volume), ("capacity", capacity)])
            }
        }
    }
}

/// IoU of the particles' silhouette seen along axis `along` (0: looking along Y, so the
/// front view shows x and z; 1: looking along X) with `target(u, z)`, u measured from the
/// material's centroid, on a square grid of `cell`. A particle covers the cell it is in and
/// every cell whose centre lies within the square its cube of material (of the side given
/// with it) casts: a coarse grid's particles, farther apart than a cell, would otherwise
/// leave holes between them and score a perfect shape far below a fine grid's.
fn silhouette_iou(
    x: &[(Vec3, f64)],
    centre: Vec3,
    along: usize,
    cell: f64,
    target: &dyn Fn(f64, f64) -> bool,
) -> f64 {
    use std::collections::BTreeSet;
    let index = |v: f64| (v / cell).floor() as i64;
    // Cells whose centres lie in [v - half, v + half].
    let span = |v: f64, half: f64| {
        let first = ((v - half) / cell - 0.5).ceil() as i64;
        let last = ((v + half) / cell - 0.5).floor() as i64;
        first.min(index(v))..=last.max(index(v))
    };
    let mut material = BTreeSet::new();
    for (p, side) in x {
        let u = f64::from(if along == 0 { p.x - centre.x } else { p.y - centre.y });
        let z = f64::from(p.z);
        // At most two cells either side, whatever the volume claims.
        let half = (side / 2.0).min(2.0 * cell);
        for i in span(u, half) {
            for k in span(z, half) {
                material.insert((i, k));
            }
        }
    }
    // The target's cells over a window holding both shapes.
    let (lo, hi) = (-0.3 / cell, 0.3 / cell);
    let mut target_cells = BTreeSet::new();
    for i in lo as i64..hi as i64 {
        for k in 0..(hi as i64) {
            let (u, z) = ((i as f64 + 0.5) * cell, (k as f64 + 0.5) * cell);
            if target(u, z) {
                target_cells.insert((i, k));
            }
        }
    }
    let both = material.intersection(&target_cells).count();
    let either = material.union(&target_cells).count();
    if either == 0 { 0.0 } else { both as f64 / either as f64 }
}
