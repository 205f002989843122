//! The render service: `Render.RenderTool` builds a design and renders it from the named
//! views as PNGs; `Render.RenderRollout` rolls a candidate out on a task with its frames
//! recorded and films it as a GIF (`film`). One wgpu renderer (a GPU, or lavapipe on a
//! CPU) is made on the first request and kept; renders run on the blocking pool, one at a
//! time.

pub mod film;

use std::sync::{Arc, Mutex};

use rpc::v1::render_server::{Render, RenderServer};
use rpc::v1::{
    Image, RenderRolloutReply, RenderRolloutRequest, RenderToolReply, RenderToolRequest,
};
use rpc::{ErrorCode, RpcError};
use tonic::{Request, Response, Status};

#[derive(Debug, Clone, Default)]
pub struct RenderService {
    renderer: Arc<Mutex<Option<render::Renderer>>>,
}

impl RenderService {
    pub fn server() -> RenderServer<RenderService> {
        RenderServer::new(RenderService::default())
    }

    fn render(&self, request: &RenderToolRequest) -> Result<RenderToolReply, RpcError> {
        if !(16..=2048).contains(&request.size) {
            return Err(RpcError::invalid(
                "size",
                format!("must be within [16, 2048], got {}", request.size),
            ));
        }
        let views: Vec<render::View> = if request.views.is_empty() {
            render::View::ALL.to_vec()
        } else {
            request
                .views
                .iter()
                .enumerate()
                .map(|(i, name)| {
                    render::View::ALL.into_iter().find(|v| v.name() == name).ok_or_else(|| {
                        RpcError::invalid(
                            &format!("views[{i}]"),
                            format!("'{name}' is not one of front, side, top, iso, iso_back"),
                        )
                    })
                })
                .collect::<Result<_, _>>()?
        };
        let design = tool::ToolDesign::from_json(&request.design_json)
            .map_err(|e| RpcError::invalid("design_json", e))?;
        let built = tool::build(&design, &tool::NoMeshSource, &tool::BuildOptions::default())
            .map_err(|e| RpcError::invalid("design_json", format!("does not build: {e}")))?;
        let scene = render::tools::tool_scene(&built);
        let mut held =
            self.renderer.lock().map_err(|_| RpcError::internal("the renderer was poisoned"))?;
        let renderer = opened(&mut held)?;
        let mut images = Vec::with_capacity(views.len());
        for view in views {
            let image = renderer
                .render_view(&scene, view, request.size, request.size)
                .map_err(|e| RpcError::internal(format!("rendering {}: {e}", view.name())))?;
            let png = image.to_png().map_err(|e| RpcError::internal(format!("encoding: {e}")))?;
            images.push(Image { view: view.name().into(), png });
        }
        Ok(RenderToolReply { images })
    }

    fn film(&self, request: &RenderRolloutRequest) -> Result<RenderRolloutReply, RpcError> {
        let task = tasks::TaskSpec::from_json(&request.task_json)
            .map_err(|e| RpcError::invalid("task_json", e))?;
        let candidate: pipeline::Candidate = serde_json::from_str(&request.candidate_json)
            .map_err(|e| RpcError::invalid("candidate_json", e))?;
        let sim =
            pipeline::Simulator { frame_every: Some(film::FRAME_SECONDS), ..Default::default() };
        let rollout = sim
            .rollout(&task, &candidate, request.seed)
            .map_err(|e| RpcError::invalid("candidate_json", format!("does not roll out: {e}")))?;
        let film = film::Film::of(&task, &rollout).map_err(RpcError::internal)?;
        let mut held =
            self.renderer.lock().map_err(|_| RpcError::internal("the renderer was poisoned"))?;
        let gif = film
            .gif(opened(&mut held)?)
            .map_err(|e| RpcError::internal(format!("filming: {e}")))?;
        let frames = film.frames.len() as u32;
        Ok(RenderRolloutReply { gif, frames, seconds: rollout.world.time })
    }
}

/// The renderer, opened on first use; no adapter is `unavailable`.
fn opened(held: &mut Option<render::Renderer>) -> Result<&render::Renderer, RpcError> {
    if held.is_none() {
        let made = render::Renderer::new().map_err(|e| {
            RpcError::new(ErrorCode::Unavailable, format!("no renderer on this machine: {e}"))
        })?;
        *held = Some(made);
    }
    held.as_ref().ok_or_else(|| RpcError::internal("no renderer"))
}

/// `work` on the blocking pool, its answer as the RPC's reply.
async fn blocking<R: Send + 'static>(
    work: impl FnOnce() -> Result<R, RpcError> + Send + 'static,
) -> Result<Response<R>, Status> {
    let reply = tokio::task::spawn_blocking(work)
        .await
        .map_err(|e| RpcError::internal(format!("the renderer stopped: {e}")))??;
    Ok(Response::new(reply))
}

#[tonic::async_trait]
impl Render for RenderService {
    async fn render_rollout(
        &self,
        request: Request<RenderRolloutRequest>,
    ) -> Result<Response<RenderRolloutReply>, Status> {
        let (request, service) = (request.into_inner(), self.clone());
        blocking(move || service.film(&request)).await
    }

    async fn render_tool(
        &self,
        request: Request<RenderToolRequest>,
    ) -> Result<Response<RenderToolReply>, Status> {
        let (request, service) = (request.into_inner(), self.clone());
        blocking(move || service.render(&request)).await
    }
}
