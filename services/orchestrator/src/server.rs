//! The `Orchestrator` gRPC service: submissions (a built-in task or a task document, with
//! options and an idempotency key) become a job in the store and its queue item in one
//! transaction; jobs and their generations are read back from the store.

use rpc::v1::orchestrator_server::{Orchestrator as OrchestratorRpc, OrchestratorServer};
use rpc::v1::submit_request::Task;
use rpc::v1::{GenerationList, GetJobRequest, Job, SubmitReply, SubmitRequest};
use rpc::{ErrorCode, RpcError};
use store::{Records, Store};
use tonic::{Request, Response, Status};

use crate::JobOptions;

#[derive(Debug, Clone)]
pub struct OrchestratorService {
    pub store: Store,
}

impl OrchestratorService {
    pub fn server(self) -> OrchestratorServer<OrchestratorService> {
        OrchestratorServer::new(self)
    }
}

fn unavailable(e: store::StoreError) -> RpcError {
    RpcError::new(ErrorCode::Unavailable, format!("the store: {e}"))
}

/// The longest idempotency key taken.
const MAX_KEY: usize = 200;

/// A submission checked: the task, its document and the options; or the rule broken.
pub fn check_submission(
    request: &SubmitRequest,
) -> Result<(tasks::TaskSpec, serde_json::Value, JobOptions), RpcError> {
    let task = match &request.task {
        Some(Task::Builtin(name)) => {
            tasks::TaskSpec::builtin(name).map_err(|e| RpcError::invalid("builtin", e))?
        }
        Some(Task::TaskJson(text)) => {
            tasks::TaskSpec::from_json(text).map_err(|e| RpcError::invalid("task_json", e))?
        }
        None => return Err(RpcError::invalid("task", "give a builtin name or a task_json")),
    };
    let options = crate::options::from_rpc(request.options.as_ref())?;
    options.validate().map_err(|e| RpcError::invalid(&format!("options.{}", e.field), e.rule))?;
    if request.idempotency_key.len() > MAX_KEY {
        return Err(RpcError::invalid(
            "idempotency_key",
            format!("must be at most {MAX_KEY} bytes, got {}", request.idempotency_key.len()),
        ));
    }
    let spec = serde_json::to_value(&task).map_err(|e| RpcError::internal(e.to_string()))?;
    Ok((task, spec, options))
}

/// A job as the service reports it.
pub async fn job(store: &Store, job_id: i64) -> Result<Job, RpcError> {
    let record = store.job_record(job_id).await.map_err(unavailable)?.ok_or_else(|| {
        RpcError::new(ErrorCode::NotFound, format!("job {job_id} does not exist"))
    })?;
    let last = store.last_generation(job_id).await.map_err(unavailable)?;
    let options: JobOptions = serde_json::from_value(record.options.clone()).unwrap_or_default();
    Ok(Job {
        job_id,
        task: record.task_name,
        state: record.state.to_string(),
        stage: record.stage,
        generations_done: last.as_ref().map_or(0, |g| g.index + 1),
        generations: options.generations,
        best_score: pipeline::job::best_so_far(
            record.result.as_ref(),
            last.as_ref().map(|g| &g.checkpoint),
        )
        .unwrap_or(0.0),
        result_json: record.result.map(|r| r.to_string()).unwrap_or_default(),
        error: record.error.unwrap_or_default(),
    })
}

#[tonic::async_trait]
impl OrchestratorRpc for OrchestratorService {
    async fn submit(
        &self,
        request: Request<SubmitRequest>,
    ) -> Result<Response<SubmitReply>, Status> {
        let request = request.into_inner();
        let (task, spec, options) = check_submission(&request)?;
        let options =
            serde_json::to_value(&options).map_err(|e| RpcError::internal(e.to_string()))?;
        let key = Some(request.idempotency_key.as_str()).filter(|k| !k.is_empty());
        let submitted =
            self.store.submit(&task.name, &spec, &options, key, None).await.map_err(unavailable)?;
        tracing::info!(job = submitted.job_id, task = %task.name, created = submitted.created, "submitted");
        Ok(Response::new(SubmitReply { job_id: submitted.job_id, created: submitted.created }))
    }

    async fn get_job(&self, request: Request<GetJobRequest>) -> Result<Response<Job>, Status> {
        Ok(Response::new(job(&self.store, request.into_inner().job_id).await?))
    }

    async fn list_generations(
        &self,
        request: Request<GetJobRequest>,
    ) -> Result<Response<GenerationList>, Status> {
        let job_id = request.into_inner().job_id;
        job(&self.store, job_id).await?;
        let generations = self.store.generations(job_id).await.map_err(unavailable)?;
        Ok(Response::new(GenerationList {
            generations: generations
                .into_iter()
                .map(|g| rpc::v1::Generation {
                    index: g.index,
                    best: g.best,
                    mean: g.mean,
                    worst: g.worst,
                })
                .collect(),
        }))
    }
}
