//! The designer service: `Designer.Design` turns a task and a method into the starting
//! candidate (the offline designer's tool and the offline planner's plan for it, a retrieved
//! tool, or the gripper alone), exactly as `robotsmith run` starts, so a job run through the
//! services searches from the same point. The work runs on the blocking pool.

use rpc::v1::designer_server::{Designer, DesignerServer};
use rpc::v1::{DesignReply, DesignRequest};
use rpc::{RpcError, to_json};
use tonic::{Request, Response, Status};

/// The service, stateless.
#[derive(Debug, Clone, Default)]
pub struct DesignerService;

impl DesignerService {
    pub fn server() -> DesignerServer<DesignerService> {
        DesignerServer::new(DesignerService)
    }
}

/// A task's JSON, parsed and validated, or the rule it breaks under `field`.
pub fn parse_task(field: &str, text: &str) -> Result<tasks::TaskSpec, RpcError> {
    tasks::TaskSpec::from_json(text).map_err(|e| RpcError::invalid(field, e))
}

/// The design for a request, or why not.
pub fn design(request: &DesignRequest) -> Result<DesignReply, RpcError> {
    let task = parse_task("task_json", &request.task_json)?;
    let method =
        pipeline::Method::parse(&request.method).map_err(|e| RpcError::invalid("method", e))?;
    let start = pipeline::start(&task, method, &tool::BuildOptions::default())
        .map_err(|e| RpcError::invalid("task_json", format!("no starting candidate: {e}")))?;
    if !start.meshes.is_empty() {
        return Err(RpcError::invalid(
            "method",
            format!("'{}' makes mesh parts, which the services do not carry yet", method.name()),
        ));
    }
    Ok(DesignReply {
        design_json: match &start.design {
            Some(d) => to_json(d)?,
            None => String::new(),
        },
        candidate_json: to_json(&start.candidate)?,
        note: start.note,
    })
}

#[tonic::async_trait]
impl Designer for DesignerService {
    async fn design(
        &self,
        request: Request<DesignRequest>,
    ) -> Result<Response<DesignReply>, Status> {
        let request = request.into_inner();
        let reply = tokio::task::spawn_blocking(move || design(&request))
            .await
            .map_err(|e| RpcError::internal(format!("the designer stopped: {e}")))??;
        Ok(Response::new(reply))
    }
}
