//! A rollout as film: its recorded frames turned into render scenes of the task (with the
//! tool where it was placed) and played as a GIF. One rule for `robotsmith run`, which
//! films its best rollout in process, and the render service, which films a job's best.

use render::scenes::SceneTemplate;
use tasks::TaskSpec;

/// Simulated seconds between recorded frames, how much faster than real time the GIF
/// plays, its size in pixels, and the most frames it holds.
pub const FRAME_SECONDS: f64 = 0.1;
const SPEEDUP: f64 = 2.0;
const GIF_SIZE: u32 = 320;
const GIF_FRAMES: usize = 120;

/// A rollout's scene template and its frames as scenes.
pub struct Film {
    pub template: SceneTemplate,
    pub frames: Vec<render::Scene>,
}

impl std::fmt::Debug for Film {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Film").field("frames", &self.frames.len()).finish_non_exhaustive()
    }
}

impl Film {
    /// The film of `rollout` (recorded with frames) on `task`, in the scene it ran.
    pub fn of(task: &TaskSpec, rollout: &pipeline::Rollout) -> Result<Film, String> {
        if rollout.frames.is_empty() {
            return Err("the rollout was recorded without frames".into());
        }
        let mesh = rollout.mesh.clone();
        let lookup = |name: &str| match (&mesh, name == tasks::task::TOOL) {
            (Some(m), true) => Some(m.clone()),
            _ => task.mesh(name),
        };
        let template =
            SceneTemplate::from_spec(&rollout.scene, &lookup).map_err(|e| e.to_string())?;
        let frames = rollout.frames.iter().map(|f| template.frame(f)).collect();
        Ok(Film { template, frames })
    }

    /// The film as a GIF from the iso view, at most [`GIF_FRAMES`] frames.
    pub fn gif(&self, renderer: &render::Renderer) -> Result<Vec<u8>, render::RenderError> {
        let every = self.frames.len().div_ceil(GIF_FRAMES).max(1);
        let delay = (every as f64 * FRAME_SECONDS * 1000.0 / SPEEDUP) as u32;
        render::rollout_gif(renderer, &self.frames, render::View::Iso, every, GIF_SIZE, delay)
    }
}
