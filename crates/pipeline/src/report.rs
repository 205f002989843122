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

/// The search as a chart (SVG, 640 x 360): generations on x (0 is the start), the score
/// on y from 0 to 1 with ticks; each generation's best, mean and worst candidate, the best
/// so far, the start's score and the task's success line, with a legend.
pub fn scores_svg(start: f64, generations: &[Generation]) -> String {
    let mut svg = String::new();
    if let Err(e) = draw_scores(&mut svg, start, generations) {
        // Only a drawing bug lands here; the chart says so rather than failing the job.
        return format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"640\" height=\"60\">\
             <text x=\"10\" y=\"30\">scores not drawn: {e}</text></svg>\n"
        );
    }
    svg
}

fn draw_scores(
    svg: &mut String,
    start: f64,
    generations: &[Generation],
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let stats = |g: &Generation| {
        let n = g.scores.len().max(1) as f64;
        let worst = g.scores.iter().copied().fold(f64::INFINITY, f64::min);
        let mean = g.scores.iter().sum::<f64>() / n;
        (mean, if worst.is_finite() { worst } else { 0.0 })
    };
    let last = generations.len().max(1) as i32;
    let root = SVGBackend::with_string(svg, (640, 360)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("score per generation", ("sans-serif", 22))
        .margin(12)
        .margin_right(170)
        .x_label_area_size(36)
        .y_label_area_size(44)
        .build_cartesian_2d(0..last, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc("generation (0: the start)")
        .y_desc("score")
        .x_labels((generations.len() + 1).min(11))
        .y_labels(6)
        .y_label_formatter(&|y| format!("{y:.1}"))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let success = tasks::metric::SUCCESS;
    let per_generation = |value: &dyn Fn(&Generation) -> f64| -> Vec<(i32, f64)> {
        std::iter::once((0, start))
            .chain(generations.iter().enumerate().map(|(i, g)| (i as i32 + 1, value(g))))
            .collect()
    };
    // (label, colour, line width, points, marked at each generation)
    let lines = [
        (format!("success ({success})"), RED, 1, vec![(0, success), (last, success)], false),
        (
            format!("start ({start:.3})"),
            RGBColor(150, 150, 150),
            1,
            vec![(0, start), (last, start)],
            false,
        ),
        ("best so far".into(), RGBColor(31, 119, 180), 3, per_generation(&|g| g.best_so_far), true),
        ("best".into(), RGBColor(44, 160, 44), 1, per_generation(&|g| g.best), true),
        ("mean".into(), RGBColor(255, 127, 14), 1, per_generation(&|g| stats(g).0), true),
        ("worst".into(), RGBColor(148, 103, 189), 1, per_generation(&|g| stats(g).1), true),
    ];
    // The legend in the margin right of the plot, clear of the lines.
    let (legend_x, legend_y) = (640 - 160, 48);
    for (k, (label, colour, width, points, marked)) in lines.iter().enumerate() {
        chart.draw_series(LineSeries::new(points.clone(), colour.stroke_width(*width)))?;
        if *marked {
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, colour.filled())))?;
        }
        let y = legend_y + 24 * k as i32;
        root.draw(&PathElement::new(
            [(legend_x, y), (legend_x + 22, y)],
            colour.stroke_width((*width).max(2)),
        ))?;
        root.draw(&Text::new(
            label.clone(),
            (legend_x + 30, y - 7),
            ("sans-serif", 15).into_font().color(&BLACK),
        ))?;
    }
    root.present()?;
    Ok(())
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

    #[test]
    fn the_scores_chart_has_axes_ticks_a_legend_and_every_generation() {
        let g = |index: usize, scores: Vec<f64>, best_so_far: f64| Generation {
            index,
            best: scores.iter().copied().fold(0.0, f64::max),
            scores,
            best_so_far,
        };
        let gens = [g(0, vec![0.2, 0.4, 0.0], 0.4), g(1, vec![0.9, 0.5, 0.1], 0.9)];
        let svg = scores_svg(0.3, &gens);
        if let Ok(path) = std::env::var("SCORES_SVG_OUT") {
            std::fs::write(path, &svg).unwrap();
        }
        assert!(svg.starts_with("<svg"), "{svg}");
        for text in [
            "generation (0: the start)",
            "score",
            "best so far",
            "mean",
            "worst",
            "start (0.300)",
            "success (0.8)",
        ] {
            assert!(svg.contains(text), "no '{text}' in the chart");
        }
        // Ticks on both axes, labelled.
        for tick in ["0.0", "0.4", "1.0", "0", "1", "2"] {
            assert!(svg.lines().any(|l| l.trim() == tick), "no tick '{tick}' in the chart");
        }
        // Six lines (success, start, four series), each series a point per generation
        // and one for the start.
        assert!(svg.matches("<polyline").count() >= 6, "{svg}");
        assert_eq!(svg.matches("<circle").count(), 4 * 3, "{svg}");
    }
}
