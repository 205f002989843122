//! Joint-space motion planning: RRT-Connect with collision-checked edges, path shortcutting,
//! and time parametrisation within the joint velocity limits.

use std::time::{Duration, Instant};

use crate::collision::CollisionScene;
use crate::description::RobotDescription;
use crate::ik::SplitMix;

/// How a plan is searched for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// Longest tree edge, radians (the largest joint change).
    pub step: f64,
    /// Edges are checked for collisions at least this finely, radians.
    pub check_resolution: f64,
    /// Tree extensions before giving up; the search is deterministic for a seed up to here.
    pub max_iterations: usize,
    /// A wall-clock stop on top of `max_iterations`, for callers that must answer in time
    /// (when it fires first, the outcome depends on the machine's speed).
    pub time_budget: Option<Duration>,
    pub shortcut_attempts: usize,
    pub seed: u64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            step: 0.2,
            check_resolution: 0.02,
            max_iterations: 20_000,
            time_budget: Some(Duration::from_secs(10)),
            shortcut_attempts: 200,
            seed: 0,
        }
    }
}

/// Why no plan came back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("the start configuration touches {0}")]
    StartInCollision(String),
    #[error("the goal configuration touches {0}")]
    GoalInCollision(String),
    #[error("{0}")]
    BadInput(String),
    #[error("no collision-free path found within {iterations} extensions")]
    NotFound { iterations: usize },
}

/// A path with a time for every waypoint.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub times: Vec<f64>,
    pub waypoints: Vec<Vec<f64>>,
}

impl Trajectory {
    pub fn duration(&self) -> f64 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// The configuration at time `t`, interpolated linearly between waypoints.
    pub fn sample(&self, t: f64) -> Vec<f64> {
        let Some(last) = self.waypoints.last() else { return Vec::new() };
        let k = self.times.partition_point(|&x| x <= t);
        if k == 0 {
            return self.waypoints[0].clone();
        }
        if k >= self.times.len() {
            return last.clone();
        }
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        lerp(&self.waypoints[k - 1], &self.waypoints[k], s)
    }
}

fn lerp(a: &[f64], b: &[f64], s: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect()
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

struct Tree {
    nodes: Vec<Vec<f64>>,
    parent: Vec<usize>,
}

impl Tree {
    fn new(root: Vec<f64>) -> Tree {
        Tree { nodes: vec![root], parent: vec![usize::MAX] }
    }

    fn nearest(&self, q: &[f64]) -> usize {
        let mut best = (0, f64::INFINITY);
        for (i, n) in self.nodes.iter().enumerate() {
            let d = n.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    fn add(&mut self, q: Vec<f64>, parent: usize) -> usize {
        self.nodes.push(q);
        self.parent.push(parent);
        self.nodes.len() - 1
    }

    /// Root to node `i`.
    fn path_to(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        while i != usize::MAX {
            out.push(self.nodes[i].clone());
            i = self.parent[i];
        }
        out.reverse();
        out
    }
}

impl RobotDescription {
    /// Whether the straight joint-space segment from `a` to `b` is free of collisions.
    pub fn segment_is_free(
        &self,
        a: &[f64],
        b: &[f64],
        scene: &CollisionScene,
        resolution: f64,
    ) -> bool {
        let steps = (distance(a, b) / resolution.max(1e-4)).ceil().max(1.0) as usize;
        (1..=steps).all(|k| self.collision(&lerp(a, b, k as f64 / steps as f64), scene).is_none())
    }

    /// A collision-free joint-space path from `start` to `goal` (both included).
    pub fn plan(
        &self,
        start: &[f64],
        goal: &[f64],
        scene: &CollisionScene,
        o: &PlanOptions,
    ) -> Result<Vec<Vec<f64>>, PlanError> {
        for (name, q) in [("start", start), ("goal", goal)] {
            if q.len() != self.dof() || q.iter().any(|v| !v.is_finite()) {
                return Err(PlanError::BadInput(format!(
                    "{name} needs {} finite joint values",
                    self.dof()
                )));
            }
            if let Some((i, _)) = q
                .iter()
                .zip(&self.joints)
                .enumerate()
                .find(|(_, (v, j))| !(j.q_min..=j.q_max).contains(*v))
            {
                return Err(PlanError::BadInput(format!(
                    "{name}[{i}] is outside the joint limits"
                )));
            }
        }
        if let Some(o) = self.collision(start, scene) {
            return Err(PlanError::StartInCollision(o));
        }
        if let Some(o) = self.collision(goal, scene) {
            return Err(PlanError::GoalInCollision(o));
        }
        if self.segment_is_free(start, goal, scene, o.check_resolution) {
            return Ok(vec![start.to_vec(), goal.to_vec()]);
        }
        let began = Instant::now();
        let mut rng = SplitMix::new(o.seed ^ 0x0A1B_2C3D_4E5F_6071);
        let mut trees = [Tree::new(start.to_vec()), Tree::new(goal.to_vec())];
        // `flipped` says whether trees[0] is currently the goal tree.
        let mut flipped = false;
        for iteration in 0..o.max_iterations {
            if o.time_budget.is_some_and(|b| began.elapsed() > b) {
                return Err(PlanError::NotFound { iterations: iteration });
            }
            let sample: Vec<f64> = self
                .joints
                .iter()
                .map(|j| j.q_min + (j.q_max - j.q_min) * rng.next_f64())
                .collect();
            let [a, b] = &mut trees;
            if let Some(new) = self.extend(a, &sample, scene, o) {
                let target = a.nodes[new].clone();
                // Greedily grow the other tree all the way towards the new node.
                while let Some(i) = self.extend(b, &target, scene, o) {
                    if distance(&b.nodes[i], &target) < 1e-9 {
                        let (mut from_a, mut from_b) = (a.path_to(new), b.path_to(i));
                        from_b.reverse();
                        from_a.extend(from_b.into_iter().skip(1));
                        if flipped {
                            from_a.reverse();
                        }
                        return Ok(self.shortcut(from_a, scene, o, &mut rng));
                    }
                }
            }
            trees.swap(0, 1);
            flipped = !flipped;
        }
        Err(PlanError::NotFound { iterations: o.max_iterations })
    }

    /// Step from the tree's nearest node towards `q` by at most `step`; the new node's index.
    fn extend(
        &self,
        tree: &mut Tree,
        q: &[f64],
        scene: &CollisionScene,
        o: &PlanOptions,
    ) -> Option<usize> {
        let near = tree.nearest(q);
        let from = &tree.nodes[near];
        let d = distance(from, q);
        let to = if d <= o.step { q.to_vec() } else { lerp(from, q, o.step / d) };
        if distance(from, &to) < 1e-12
            || !self.segment_is_free(from, &to, scene, o.check_resolution)
        {
            return None;
        }
        Some(tree.add(to, near))
    }

    /// Replace stretches of the path by straight segments where they are free.
    fn shortcut(
        &self,
        mut path: Vec<Vec<f64>>,
        scene: &CollisionScene,
        o: &PlanOptions,
        rng: &mut SplitMix,
    ) -> Vec<Vec<f64>> {
        for _ in 0..o.shortcut_attempts {
            if path.len() <= 2 {
                break;
            }
            let i = (rng.next_f64() * path.len() as f64) as usize % path.len();
            let j = (rng.next_f64() * path.len() as f64) as usize % path.len();
            let (i, j) = (i.min(j), i.max(j));
            if j <= i + 1 {
                continue;
            }
            if self.segment_is_free(&path[i], &path[j], scene, o.check_resolution) {
                path.drain(i + 1..j);
            }
        }
        path
    }

    /// Times for a path: each segment at the fastest constant speed that keeps every joint
    /// within `speed_scale` of its velocity limit.
    pub fn time_parametrise(&self, path: &[Vec<f64>], speed_scale: f64) -> Trajectory {
        let scale = speed_scale.clamp(1e-3, 1.0);
        let mut times = Vec::with_capacity(path.len());
        let mut t = 0.0;
        for (k, q) in path.iter().enumerate() {
            if k > 0 {
                let seg = path[k - 1]
                    .iter()
                    .zip(q)
                    .zip(&self.joints)
                    .map(|((a, b), j)| (b - a).abs() / (j.velocity * scale));
                t += seg.fold(0.0, f64::max);
            }
            times.push(t);
        }
        Trajectory { times, waypoints: path.to_vec() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::Obstacle;
    use crate::ik::{IkOptions, pose_from_euler_degrees};
    use glam::{DAffine3, DVec3};
    use parry3d::shape::SharedShape;

    fn wall_scene() -> CollisionScene {
        // A wall 0.5 m tall and 0.6 m long across the table in front of the robot, and the floor.
        CollisionScene {
            obstacles: vec![
                Obstacle {
                    name: "wall".into(),
                    shape: SharedShape::cuboid(0.15, 0.01, 0.25),
                    pose: DAffine3::from_translation(DVec3::new(0.5, 0.0, 0.25)),
                },
                Obstacle {
                    name: "floor".into(),
                    shape: SharedShape::cuboid(2.0, 2.0, 0.05),
                    pose: DAffine3::from_translation(DVec3::new(0.0, 0.0, -0.05)),
                },
            ],
            attached: Vec::new(),
            margin: 0.0,
        }
    }

    fn ik(panda: &RobotDescription, pos: DVec3) -> Vec<f64> {
        let target = pose_from_euler_degrees(pos, [180.0, 0.0, 0.0]);
        panda.inverse_kinematics(target, None, &IkOptions::default()).unwrap().q
    }

    #[test]
    fn a_path_goes_around_a_wall_and_never_touches_it() {
        let panda = RobotDescription::panda();
        let scene = wall_scene();
        let start = ik(&panda, DVec3::new(0.5, -0.25, 0.2));
        let goal = ik(&panda, DVec3::new(0.5, 0.25, 0.2));
        assert!(
            panda.collision(&start, &scene).is_none() && panda.collision(&goal, &scene).is_none()
        );
        assert!(!panda.segment_is_free(&start, &goal, &scene, 0.02), "the wall must be in the way");
        let path = panda.plan(&start, &goal, &scene, &PlanOptions::default()).unwrap();
        assert_eq!(path.first().unwrap(), &start);
        assert_eq!(path.last().unwrap(), &goal);
        // Check the executed path far more finely than the planner did.
        let trajectory = panda.time_parametrise(&path, 1.0);
        let steps = (trajectory.duration() / 0.002).ceil() as usize;
        for k in 0..=steps {
            let q = trajectory.sample(k as f64 * 0.002);
            assert!(panda.collision(&q, &scene).is_none(), "collides at t = {}", k as f64 * 0.002);
        }
        // And within the velocity limits.
        for w in trajectory.waypoints.windows(2).zip(trajectory.times.windows(2)) {
            let ((a, b), dt) = ((&w.0[0], &w.0[1]), w.1[1] - w.1[0]);
            for ((x, y), j) in a.iter().zip(b).zip(&panda.joints) {
                assert!((y - x).abs() / dt <= j.velocity * (1.0 + 1e-9));
            }
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_path() {
        let panda = RobotDescription::panda();
        let scene = wall_scene();
        let (start, goal) =
            (ik(&panda, DVec3::new(0.5, -0.25, 0.2)), ik(&panda, DVec3::new(0.5, 0.25, 0.2)));
        let o = PlanOptions { time_budget: None, ..PlanOptions::default() };
        assert_eq!(
            panda.plan(&start, &goal, &scene, &o).unwrap(),
            panda.plan(&start, &goal, &scene, &o).unwrap()
        );
    }

    #[test]
    fn the_margin_keeps_paths_away_from_obstacles() {
        let panda = RobotDescription::panda();
        let q = ik(&panda, DVec3::new(0.5, 0.0, 0.3));
        // The finger capsules reach 13.6 mm past the TCP; a slab 1 cm below their tips.
        let top = 0.3 - 0.0136 - 0.01;
        let slab = Obstacle {
            name: "slab".into(),
            shape: SharedShape::cuboid(0.1, 0.1, 0.01),
            pose: DAffine3::from_translation(DVec3::new(0.5, 0.0, top - 0.01)),
        };
        let mut scene = CollisionScene { obstacles: vec![slab], attached: Vec::new(), margin: 0.0 };
        assert_eq!(panda.collision(&q, &scene), None);
        scene.margin = 0.02;
        assert_eq!(panda.collision(&q, &scene).as_deref(), Some("slab"));
    }

    #[test]
    fn a_goal_inside_the_wall_is_refused_by_name() {
        let panda = RobotDescription::panda();
        let scene = wall_scene();
        let start = ik(&panda, DVec3::new(0.5, -0.25, 0.2));
        let goal = ik(&panda, DVec3::new(0.5, 0.0, 0.2));
        let e = panda.plan(&start, &goal, &scene, &PlanOptions::default()).unwrap_err();
        assert_eq!(e, PlanError::GoalInCollision("wall".into()));
    }
}
