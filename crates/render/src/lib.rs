//! Offscreen rendering with wgpu, the only crate that depends on it: tools and scenes from
//! named, deterministic views, contact sheets of those views, and animated GIFs of
//! rollouts. Runs on a GPU or, without one, on Mesa's lavapipe; no window or display.
//!
//! [`Scene`] is plain data (coloured meshes at poses, particle clouds); [`tools`] and
//! [`scenes`] build it from a built tool and from a simulation scene or world. A
//! [`Renderer`] draws a scene through a [`Camera`], usually one fitted for a [`View`].

pub mod camera;
mod font;
pub mod gpu;
pub mod image;
pub mod scene;
pub mod scenes;
pub mod tools;

pub use camera::{Camera, Projection, View};
pub use gpu::Renderer;
pub use image::{Image, Note, contact_sheet, encode_gif};
pub use scene::{Colour, Object, Particles, Scene};

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(
        "no Vulkan adapter found ({0}); without a GPU install Mesa's software renderer \
         lavapipe, Debian package mesa-vulkan-drivers (apt-get install mesa-vulkan-drivers)"
    )]
    NoAdapter(String),
    #[error("the adapter refused to open a device: {0}")]
    Device(String),
    #[error("image size {width}x{height} is outside 1..={max} pixels a side")]
    Size { width: u32, height: u32, max: u32 },
    #[error("the scene's {what} need {bytes} bytes, more than the device's {max} a buffer")]
    TooLarge { what: &'static str, bytes: u64, max: u64 },
    #[error("failed to read the picture back from the device: {0}")]
    Readback(String),
    #[error("failed to encode {format}: {reason}")]
    Encode { format: &'static str, reason: String },
    #[error("{0}")]
    Scene(String),
}

pub type RenderResult<T> = Result<T, RenderError>;

/// The default picture size, pixels a side.
pub const DEFAULT_SIZE: u32 = 512;

/// One picture per named view, in [`View::ALL`]'s order.
pub fn render_views(
    renderer: &Renderer,
    scene: &Scene,
    width: u32,
    height: u32,
) -> RenderResult<Vec<(View, Image)>> {
    View::ALL.iter().map(|&v| Ok((v, renderer.render_view(scene, v, width, height)?))).collect()
}

/// Render every `every`-th frame of a rollout from one view into an animated GIF, the
/// camera fitted once to the first frame (the scene as set up) so that it does not move,
/// and a splash flung far off does not shrink the scene to a dot; `delay_ms` per frame.
pub fn rollout_gif(
    renderer: &Renderer,
    frames: &[Scene],
    view: View,
    every: usize,
    size: u32,
    delay_ms: u32,
) -> RenderResult<Vec<u8>> {
    let picked: Vec<&Scene> = frames.iter().step_by(every.max(1)).collect();
    if picked.is_empty() {
        return Err(RenderError::Scene("a rollout GIF needs at least one frame".into()));
    }
    let camera = Camera::fit(view, &picked[0].aabb(), 1.0);
    let images = picked
        .iter()
        .map(|s| renderer.render(s, &camera, size, size))
        .collect::<RenderResult<Vec<Image>>>()?;
    encode_gif(&images, delay_ms)
}
