//! The scores a run reports. The search may run on a coarser MPM grid than the task's, so
//! the start and the best are scored again on the task as written; one rule for
//! `robotsmith run` and the orchestrator, so that both report the same numbers.

use tasks::TaskSpec;

use crate::evaluate::{Candidate, Evaluation};
use crate::optimise::Optimised;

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
