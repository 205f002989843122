//! What `robotsmith run` shows while it works: on a terminal, a bar for the job's stages and
//! one for the rollouts of the step in hand (each generation's, with the best score so far
//! and the time left); elsewhere (a pipe, a log, CI) the same news as plain lines.

use std::io::IsTerminal;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use pipeline::Stage;

/// The job's stages in order, for the stage bar.
const STAGES: [Stage; 5] =
    [Stage::Design, Stage::Build, Stage::Plan, Stage::Optimise, Stage::Report];

pub struct Progress {
    bars: Option<Bars>,
    started: Instant,
    /// When the search began, for the time-left estimate.
    searching: OnceLock<Instant>,
}

struct Bars {
    multi: MultiProgress,
    stages: ProgressBar,
    /// Shown from the first rollouts on.
    rollouts: ProgressBar,
    shown: AtomicBool,
}

impl Progress {
    /// Bars when stderr is a terminal, plain lines otherwise.
    pub fn new() -> Progress {
        let bars = std::io::stderr().is_terminal().then(Bars::new);
        Progress { bars, started: Instant::now(), searching: OnceLock::new() }
    }

    pub fn seconds(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// A line of the run's story, above the bars when there are bars.
    pub fn say(&self, line: impl AsRef<str>) {
        match &self.bars {
            Some(b) => b.multi.suspend(|| println!("{}", line.as_ref())),
            None => println!("{}", line.as_ref()),
        }
    }

    /// The job moved to `stage`.
    pub fn stage(&self, stage: Stage) {
        let at = STAGES.iter().position(|s| *s == stage).unwrap_or(0);
        if stage == Stage::Optimise {
            let _ = self.searching.set(Instant::now());
        }
        match &self.bars {
            Some(b) => {
                b.stages.set_position(at as u64 + 1);
                b.stages.set_message(stage.name());
            }
            None => println!("stage {}/{}: {}", at + 1, STAGES.len(), stage.name()),
        }
    }

    /// `n` rollouts are about to run for `what` ("generation 2/5", "the start").
    pub fn rollouts(&self, n: usize, what: &str) {
        if let Some(b) = &self.bars {
            if !b.shown.swap(true, Ordering::Relaxed) {
                b.multi.add(b.rollouts.clone());
            }
            b.rollouts.reset();
            b.rollouts.set_length(n as u64);
            b.rollouts.set_prefix(what.to_string());
        }
    }

    /// One of them finished (from any thread).
    pub fn rolled_out(&self) {
        if let Some(b) = &self.bars {
            b.rollouts.inc(1);
        }
    }

    /// A generation was told its scores.
    pub fn generation(&self, at: usize, of: u32, best: f64, best_so_far: f64) {
        // Generations cost alike: the mean so far times those left.
        let left = match self.searching.get() {
            Some(t) if at > 0 && (at as u32) < of => {
                let each = t.elapsed().as_secs_f64() / at as f64;
                format!(", about {:.0} s left", each * f64::from(of - at as u32))
            }
            _ => String::new(),
        };
        let line = format!(
            "  generation {at:>3}/{of}: best {best:.3}, best so far {best_so_far:.3} ({:.0} s{left})",
            self.seconds()
        );
        match &self.bars {
            Some(b) => {
                b.rollouts.set_message(format!("best so far {best_so_far:.3}"));
                b.multi.suspend(|| println!("{line}"));
            }
            None => println!("{line}"),
        }
    }

    /// The job ended: the bars go, the lines above them stay.
    pub fn finish(&self) {
        if let Some(b) = &self.bars {
            b.stages.finish_and_clear();
            b.rollouts.finish_and_clear();
        }
    }
}

impl Bars {
    fn new() -> Bars {
        let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
        let stages = multi.add(ProgressBar::new(STAGES.len() as u64));
        stages.set_style(
            ProgressStyle::with_template(
                "{spinner} stage {pos}/{len} {msg:10} [{elapsed_precise}]",
            )
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        stages.enable_steady_tick(Duration::from_millis(200));
        let rollouts = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::hidden());
        rollouts.set_style(
            ProgressStyle::with_template(
                "  {prefix:16} [{bar:30}] {pos}/{len} rollouts, {msg}, about {eta} left",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        rollouts.set_message("best so far -");
        Bars { multi, stages, rollouts, shown: AtomicBool::new(false) }
    }
}
