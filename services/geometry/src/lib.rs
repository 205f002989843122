//! The geometry service: `Geometry.Build` validates a tool design (every broken rule named
//! by its path), builds it into one printable mesh and answers with its STL, OBJ and build
//! report. Building runs on the blocking pool.

use rpc::v1::geometry_server::{Geometry, GeometryServer};
use rpc::v1::{BuildReply, BuildRequest};
use rpc::{RpcError, to_json};
use tonic::{Request, Response, Status};

#[derive(Debug, Clone, Default)]
pub struct GeometryService;

impl GeometryService {
    pub fn server() -> GeometryServer<GeometryService> {
        GeometryServer::new(GeometryService)
    }
}

/// A design's JSON, parsed and checked, or the rules it breaks under `field`.
pub fn parse_design(field: &str, text: &str) -> Result<tool::ToolDesign, RpcError> {
    tool::ToolDesign::from_json(text).map_err(|e| RpcError::invalid(field, e))
}

pub fn build(request: &BuildRequest) -> Result<BuildReply, RpcError> {
    let design = parse_design("design_json", &request.design_json)?;
    let built = tool::build(&design, &tool::NoMeshSource, &tool::BuildOptions::default())
        .map_err(|e| RpcError::invalid("design_json", format!("does not build: {e}")))?;
    Ok(BuildReply {
        stl: geometry::io::to_stl(&built.mesh),
        obj: geometry::io::to_obj(&built.mesh),
        report_json: to_json(&built.report)?,
        glb: tool::export::glb(&built),
    })
}

#[tonic::async_trait]
impl Geometry for GeometryService {
    async fn build(&self, request: Request<BuildRequest>) -> Result<Response<BuildReply>, Status> {
        let request = request.into_inner();
        let reply = tokio::task::spawn_blocking(move || build(&request))
            .await
            .map_err(|e| RpcError::internal(format!("the builder stopped: {e}")))??;
        Ok(Response::new(reply))
    }
}
