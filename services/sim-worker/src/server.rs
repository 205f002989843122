//! The `Simulator` gRPC service of a worker process: `Evaluate` runs one rollout now (on
//! the blocking pool, outside the queue), `Status` reports the queue loop's counts.

use std::sync::Arc;
use std::sync::atomic::Ordering;

use pipeline::{Evaluator, Simulator};
use rpc::v1::simulator_server::{Simulator as SimulatorRpc, SimulatorServer};
use rpc::v1::{EvaluateReply, EvaluateRequest, StatusRequest, WorkerStatus};
use rpc::{RpcError, parse_json, to_json};
use tonic::{Request, Response, Status};

use crate::Counters;

#[derive(Debug, Clone)]
pub struct SimulatorService {
    pub name: String,
    pub simulator: Arc<Simulator>,
    pub counters: Arc<Counters>,
}

impl SimulatorService {
    pub fn server(self) -> SimulatorServer<SimulatorService> {
        SimulatorServer::new(self)
    }
}

#[tonic::async_trait]
impl SimulatorRpc for SimulatorService {
    async fn evaluate(
        &self,
        request: Request<EvaluateRequest>,
    ) -> Result<Response<EvaluateReply>, Status> {
        let request = request.into_inner();
        let task = tasks::TaskSpec::from_json(&request.task_json)
            .map_err(|e| RpcError::invalid("task_json", e))?;
        let candidate: pipeline::Candidate = parse_json("candidate_json", &request.candidate_json)?;
        let sim = self.simulator.clone();
        let evaluation =
            tokio::task::spawn_blocking(move || sim.evaluate(&task, &candidate, request.seed))
                .await
                .map_err(|e| RpcError::internal(format!("the rollout stopped: {e}")))?;
        Ok(Response::new(EvaluateReply {
            score: evaluation.score.p,
            evaluation_json: to_json(&evaluation)?,
        }))
    }

    async fn status(&self, _: Request<StatusRequest>) -> Result<Response<WorkerStatus>, Status> {
        let c = &self.counters;
        Ok(Response::new(WorkerStatus {
            name: self.name.clone(),
            completed: c.completed.load(Ordering::Relaxed),
            stale: c.stale.load(Ordering::Relaxed),
            failed: c.failed.load(Ordering::Relaxed),
        }))
    }
}
