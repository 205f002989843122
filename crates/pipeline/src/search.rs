//! The joint vector of the search: the tool's shape parameters (each within
//! [0.5 s0, 2 s0], on a log scale), where it is placed on the floor (its x and y within
//! +-0.2 m; its height and angles stay as designed: a tool moved 11 cm down into the floor
//! could not be taken, and every rigid task's first search proposal failed its grasp that
//! way, while one turned off the face it rests on falls over) and
//! every move and line of the plan (translation within +-0.2 m, rotation within +-180
//! degrees per axis), all normalised to [0, 1] with the starting candidate at 0.5.

use serde::{Deserialize, Serialize};
use sim::rollout::Action;
use tool::ToolDesign;

use crate::evaluate::Candidate;

/// Metres a move may shift from where the plan put it.
pub const MOVE_RANGE: f64 = 0.2;
/// Degrees a move may turn about each axis.
pub const TURN_RANGE: f64 = 180.0;

/// Which coordinates of the joint vector mean what.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Search {
    start: Candidate,
    /// Every tool parameter's starting value, which of them are shape sizes (those of the
    /// parts) and which the placement's position. Empty when the tool is frozen.
    values: Vec<f64>,
    shape: Vec<usize>,
    place: Vec<usize>,
    /// Indices of the plan's moves and lines.
    moves: Vec<usize>,
    /// Whether each move's rotation is searched too.
    turns: bool,
}

impl Search {
    /// The space around `start`. `freeze_tool` keeps the tool as designed (the ablation
    /// "without tool optimisation"); `turns` adds each move's rotation.
    pub fn new(start: &Candidate, freeze_tool: bool, turns: bool) -> Search {
        let params = start.tool.as_ref().map(ToolDesign::parameters).unwrap_or_default();
        let values: Vec<f64> = params.iter().map(|p| p.value).collect();
        let pick = |keep: &dyn Fn(&tool::Parameter) -> bool| -> Vec<usize> {
            if freeze_tool {
                Vec::new()
            } else {
                (0..params.len()).filter(|&i| keep(&params[i])).collect()
            }
        };
        let shape = pick(&|p| p.name.starts_with("parts.") && p.value > 0.0);
        let place = pick(&|p| p.name == "placement.pos[0]" || p.name == "placement.pos[1]");
        let moves = start
            .plan
            .iter()
            .enumerate()
            .filter(|(_, a)| matches!(a, Action::Move { .. } | Action::Line { .. }))
            .map(|(i, _)| i)
            .collect();
        Search { start: start.clone(), values, shape, place, moves, turns }
    }

    pub fn dimension(&self) -> usize {
        self.shape.len() + self.place.len() + self.moves.len() * if self.turns { 6 } else { 3 }
    }

    /// The starting candidate's coordinates: all 0.5.
    pub fn x0(&self) -> Vec<f64> {
        vec![0.5; self.dimension()]
    }

    /// Names of the coordinates, for reports.
    pub fn names(&self) -> Vec<String> {
        let params = self.start.tool.as_ref().map(ToolDesign::parameters).unwrap_or_default();
        let mut out: Vec<String> =
            self.shape.iter().chain(&self.place).map(|&i| params[i].name.clone()).collect();
        for &m in &self.moves {
            for axis in ["x", "y", "z"] {
                out.push(format!("plan[{m}].pos.{axis}"));
            }
            if self.turns {
                for axis in ["x", "y", "z"] {
                    out.push(format!("plan[{m}].euler.{axis}"));
                }
            }
        }
        out
    }

    /// The candidate at normalised coordinates `x` (clamped to [0, 1]).
    pub fn decode(&self, x: &[f64]) -> Result<Candidate, String> {
        if x.len() != self.dimension() {
            return Err(format!("expected {} coordinates, got {}", self.dimension(), x.len()));
        }
        let u = |i: usize| x[i].clamp(0.0, 1.0) * 2.0 - 1.0;
        let tool = match &self.start.tool {
            Some(start) if !self.shape.is_empty() || !self.place.is_empty() => {
                let mut values = self.values.clone();
                for (k, &i) in self.shape.iter().enumerate() {
                    values[i] = self.values[i] * 2f64.powf(u(k));
                }
                let after = self.shape.len();
                for (k, &i) in self.place.iter().enumerate() {
                    values[i] = self.values[i] + tool::PLACEMENT_RANGE * u(after + k);
                }
                Some(start.with_parameters(&values).map_err(|e| e.to_string())?)
            }
            other => other.clone(),
        };
        let mut plan = self.start.plan.clone();
        let mut i = self.shape.len() + self.place.len();
        for &m in &self.moves {
            if let Action::Move { pos, euler } | Action::Line { pos, euler, .. } = &mut plan[m] {
                for p in pos.iter_mut() {
                    *p += MOVE_RANGE * u(i);
                    i += 1;
                }
                if self.turns {
                    for e in euler.iter_mut() {
                        *e += TURN_RANGE * u(i);
                        i += 1;
                    }
                }
            }
        }
        Ok(Candidate { tool, plan })
    }
}
