//! The scores a run reports. The search may run on a coarser MPM grid than the task's, so
//! the start and the best are scored again on the task as written; one rule for
//! `robotsmith run` and the orchestrator, so that both report the same numbers; and the
//! score files a job keeps (CSV, SVG).

use tasks::TaskSpec;

use crate::evaluate::{Candidate, Evaluation};
use crate::optimise::{Generation, Optimised};

/// Which candidates the report rolls out again on the task as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rescore {
    /// The search ran on another grid: the best is scored again.
    pub best: bool,
    /// ... and the start too, when the best is not the start.
    pub start: bool,
}

impl Rescore {
    pub fn new(
        task: &TaskSpec,
        search_task: &TaskSpec,
        start: &Candidate,
        result: &Optimised,
    ) -> Rescore {
        let again = search_task != task;
        Rescore { best: again, start: again && result.best != *start }
    }

    /// The reported (initial, best) evaluations, given the rollouts this asked for.
    pub fn reported(
        &self,
        result: &Optimised,
        best: Option<Evaluation>,
        start: Option<Evaluation>,
    ) -> (Evaluation, Evaluation) {
        let best = match best {
            Some(b) if self.best => b,
            _ => result.best_evaluation.clone(),
        };
        let initial = match start {
            Some(s) if self.start => s,
            // Rescored, and the best is the start.
            _ if self.best => best.clone(),
            _ => result.initial.clone(),
        };
        (initial, best)
    }
}

/// Every candidate's score, a row each: `generation,candidate,score`.
pub fn scores_csv(generations: &[Generation]) -> String {
    let mut csv = String::from("generation,candidate,score\n");
    for g in generations {
        for (i, s) in g.scores.iter().enumerate() {
            csv.push_str(&format!("{},{i},{s}\n", g.index));
        }
    }
    csv
}

/// A line chart of the best score so far per generation, as SVG.
pub fn scores_svg(best: &[f64]) -> String {
    let (w, h, pad) = (480.0, 240.0, 30.0);
    let n = best.len().max(2) - 1;
    let points: Vec<String> = best
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let x = pad + (w - 2.0 * pad) * i as f64 / n as f64;
            let y = h - pad - (h - 2.0 * pad) * p.clamp(0.0, 1.0);
            format!("{x:.1},{y:.1}")
        })
        .collect();
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <line x1=\"{pad}\" y1=\"{y0}\" x2=\"{x1}\" y2=\"{y0}\" stroke=\"black\"/>\n\
         <line x1=\"{pad}\" y1=\"{pad}\" x2=\"{pad}\" y2=\"{y0}\" stroke=\"black\"/>\n\
         <text x=\"{pad}\" y=\"20\" font-family=\"sans-serif\" font-size=\"12\">best score so far (0..1) per generation</text>\n\
         <polyline fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"2\" points=\"{}\"/>\n</svg>\n",
        points.join(" "),
        y0 = h - pad,
        x1 = w - pad,
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::evaluate::Candidate;

    fn scored(p: f64) -> Evaluation {
        let score =
            tasks::Score { p, success: false, parts: Default::default(), reason: String::new() };
        Evaluation { score, statuses: Vec::new(), failure: None }
    }

    fn result(best: &Candidate) -> Optimised {
        Optimised {
            initial: scored(0.1),
            best: best.clone(),
            best_evaluation: scored(0.5),
            best_x: Vec::new(),
            names: Vec::new(),
            generations: Vec::new(),
            state: None,
        }
    }

    #[test]
    fn the_start_and_the_best_are_scored_again_only_off_the_tasks_grid() {
        let start = Candidate { tool: None, plan: Vec::new() };
        let other = Candidate { tool: None, plan: vec![sim::rollout::Action::Release {}] };
        let dough = TaskSpec::builtin("flatten_dough").unwrap();
        let coarse = dough.coarsened(2.0);
        // Same grid: nothing again, the search's own numbers.
        let r = Rescore::new(&dough, &dough, &start, &result(&other));
        assert_eq!(r, Rescore { best: false, start: false });
        let (i, b) = r.reported(&result(&other), Some(scored(0.9)), Some(scored(0.9)));
        assert_eq!((i.score.p, b.score.p), (0.1, 0.5));
        // Coarser grid, the best moved: both again.
        let r = Rescore::new(&dough, &coarse, &start, &result(&other));
        assert_eq!(r, Rescore { best: true, start: true });
        let (i, b) = r.reported(&result(&other), Some(scored(0.7)), Some(scored(0.2)));
        assert_eq!((i.score.p, b.score.p), (0.2, 0.7));
        // Coarser grid, the best is the start: one rollout scores both.
        let r = Rescore::new(&dough, &coarse, &start, &result(&start));
        assert_eq!(r, Rescore { best: true, start: false });
        let (i, b) = r.reported(&result(&start), Some(scored(0.6)), None);
        assert_eq!((i.score.p, b.score.p), (0.6, 0.6));
    }
}
