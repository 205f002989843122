//! The gRPC services in process on 127.0.0.1:0, through their generated clients: what each
//! answers and how each refuses bad input, with the shared error codes (the field and the
//! rule in the message, the code in the status and its `robotsmith-code` entry).
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use rpc::v1::designer_client::DesignerClient;
use rpc::v1::geometry_client::GeometryClient;
use rpc::v1::orchestrator_client::OrchestratorClient;
use rpc::v1::render_client::RenderClient;
use rpc::v1::submit_request::Task;
use rpc::{ErrorCode, RpcError};
use tonic::transport::Channel;

/// Serve the designer, geometry, render and orchestrator services (over a SQLite store)
/// on a free port; the channel to them.
async fn start(dir: &std::path::Path) -> Channel {
    let store =
        store::Store::connect(&format!("sqlite:{}", dir.join("s.db").display())).await.unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let router = tonic::transport::Server::builder()
        .add_service(designer::DesignerService::server())
        .add_service(geometry_service::GeometryService::server())
        .add_service(render_service::RenderService::server())
        .add_service(orchestrator::server::OrchestratorService { store }.server());
    tokio::spawn(router.serve_with_incoming(tonic::transport::server::TcpIncoming::from(listener)));
    Channel::from_shared(format!("http://{addr}")).unwrap().connect().await.unwrap()
}

fn refused<T: std::fmt::Debug>(r: Result<T, tonic::Status>) -> RpcError {
    let status = r.unwrap_err();
    let code = status.metadata().get(rpc::CODE_KEY).map(|v| v.to_str().unwrap().to_string());
    let e = RpcError::from(status);
    assert_eq!(code.as_deref(), Some(e.code.as_str()), "the code travels in the metadata");
    e
}

fn task_json(name: &str) -> String {
    serde_json::to_string(&tasks::TaskSpec::builtin(name).unwrap()).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn each_service_answers_and_refuses_by_field_and_code() {
    let dir = tempfile::tempdir().unwrap();
    let channel = start(dir.path()).await;

    // Designer: the offline start of a task, as `pipeline::start` gives it.
    let mut designer = DesignerClient::new(channel.clone());
    let reply = designer
        .design(rpc::v1::DesignRequest { task_json: task_json("reach"), method: "ours".into() })
        .await
        .unwrap()
        .into_inner();
    let candidate: pipeline::Candidate = serde_json::from_str(&reply.candidate_json).unwrap();
    let task = tasks::TaskSpec::builtin("reach").unwrap();
    let local = pipeline::start(&task, pipeline::Method::Ours, &Default::default()).unwrap();
    assert_eq!(candidate, local.candidate);
    assert!(reply.design_json.contains("rationale"));
    let e = refused(
        designer
            .design(rpc::v1::DesignRequest { task_json: task_json("reach"), method: "best".into() })
            .await,
    );
    assert_eq!(e.code, ErrorCode::InvalidArgument);
    assert!(e.message.starts_with("method: unknown method 'best'"), "{}", e.message);
    let e = refused(
        designer
            .design(rpc::v1::DesignRequest { task_json: "{".into(), method: "ours".into() })
            .await,
    );
    assert!(e.message.starts_with("task_json: "), "{}", e.message);

    // Geometry: a design built, and a broken one refused with its path.
    let mut geometry = GeometryClient::new(channel.clone());
    let design = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/tools/funnel.json"
    ))
    .unwrap();
    let built = geometry
        .build(rpc::v1::BuildRequest { design_json: design.clone() })
        .await
        .unwrap()
        .into_inner();
    let report: serde_json::Value = serde_json::from_str(&built.report_json).unwrap();
    let faces = report["faces"].as_u64().unwrap();
    assert!(faces > 100, "{report}");
    assert_eq!(built.stl.len() as u64, 84 + 50 * faces, "binary STL of every face");
    assert_eq!(built.obj.lines().filter(|l| l.starts_with("f ")).count() as u64, faces);
    let glb = geometry::io::import(&built.glb, geometry::io::Format::Glb).unwrap();
    assert_eq!(glb.face_count() as u64, faces, "the GLB holds every face");
    let mut broken: serde_json::Value = serde_json::from_str(&design).unwrap();
    broken["parts"][0]["colour"] = serde_json::json!("red");
    let e =
        refused(geometry.build(rpc::v1::BuildRequest { design_json: broken.to_string() }).await);
    assert_eq!(e.code, ErrorCode::InvalidArgument);
    assert!(e.message.contains("design_json") && e.message.contains("colour"), "{}", e.message);

    // Render: a bad size and a bad view are named before any rendering.
    let mut render = RenderClient::new(channel.clone());
    let e = refused(
        render
            .render_tool(rpc::v1::RenderToolRequest {
                design_json: design.clone(),
                size: 4,
                views: vec![],
            })
            .await,
    );
    assert_eq!(e.message, "size: must be within [16, 2048], got 4");
    let e = refused(
        render
            .render_tool(rpc::v1::RenderToolRequest {
                design_json: design.clone(),
                size: 64,
                views: vec!["iso".into(), "below".into()],
            })
            .await,
    );
    assert!(e.message.starts_with("views[1]: 'below' is not one of"), "{}", e.message);
    // A rollout to film: the task and the candidate are checked, each by its field.
    let film = |task_json: String, candidate_json: &str| rpc::v1::RenderRolloutRequest {
        task_json,
        candidate_json: candidate_json.into(),
        seed: 0,
    };
    let e = refused(render.render_rollout(film("{}".into(), "{}")).await);
    assert_eq!(e.code, ErrorCode::InvalidArgument);
    assert!(e.message.starts_with("task_json"), "{}", e.message);
    let reach = serde_json::to_string(&tasks::TaskSpec::builtin("reach").unwrap()).unwrap();
    let e = refused(render.render_rollout(film(reach, "{\"plan\": 3}")).await);
    assert!(e.message.starts_with("candidate_json"), "{}", e.message);

    // Orchestrator: submissions checked, a key makes one job, an unknown job is not found.
    let mut orchestrator = OrchestratorClient::new(channel);
    let submit = |task: Task, key: &str, population: Option<u32>| rpc::v1::SubmitRequest {
        task: Some(task),
        options: Some(rpc::v1::JobOptions { population, ..Default::default() }),
        idempotency_key: key.into(),
    };
    let first = orchestrator
        .submit(submit(Task::Builtin("reach".into()), "k", None))
        .await
        .unwrap()
        .into_inner();
    let again = orchestrator
        .submit(submit(Task::Builtin("reach".into()), "k", None))
        .await
        .unwrap()
        .into_inner();
    assert_eq!((first.job_id, first.created, again.job_id, again.created), (1, true, 1, false));
    let other = orchestrator
        .submit(submit(Task::TaskJson(task_json("lift_bowl")), "", None))
        .await
        .unwrap()
        .into_inner();
    assert_eq!((other.job_id, other.created), (2, true));
    let e = refused(orchestrator.submit(submit(Task::Builtin("reach".into()), "", Some(1))).await);
    assert_eq!(e.message, "options.population: must be within [2, 512], got 1");
    let e = refused(orchestrator.submit(submit(Task::Builtin("nope".into()), "", None)).await);
    assert!(e.message.starts_with("builtin: "), "{}", e.message);
    let e = refused(orchestrator.submit(rpc::v1::SubmitRequest::default()).await);
    assert_eq!(e.message, "task: give a builtin name or a task_json");
    let job =
        orchestrator.get_job(rpc::v1::GetJobRequest { job_id: 1 }).await.unwrap().into_inner();
    assert_eq!(
        (job.task.as_str(), job.state.as_str(), job.stage.as_str()),
        ("reach", "queued", "design")
    );
    assert_eq!(job.generations, 2, "robotsmith run's default budget");
    let e = refused(orchestrator.get_job(rpc::v1::GetJobRequest { job_id: 99 }).await);
    assert_eq!((e.code, e.message.as_str()), (ErrorCode::NotFound, "job 99 does not exist"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_a_service_token_set_a_call_without_it_is_refused() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let router = tonic::transport::Server::builder()
        .layer(tonic::service::InterceptorLayer::new(rpc::RequireToken::new(Some("s3cret"))))
        .add_service(designer::DesignerService::server());
    tokio::spawn(router.serve_with_incoming(tonic::transport::server::TcpIncoming::from(listener)));
    let channel = Channel::from_shared(format!("http://{addr}")).unwrap().connect().await.unwrap();
    let request =
        || rpc::v1::DesignRequest { task_json: task_json("reach"), method: "ours".into() };
    let e = refused(DesignerClient::new(channel.clone()).design(request()).await);
    assert_eq!(e.code, ErrorCode::Unauthenticated);
    assert!(e.message.contains("service token"), "{}", e.message);
    let wrong = rpc::ServiceToken::new(Some("guess")).unwrap();
    let e =
        refused(DesignerClient::with_interceptor(channel.clone(), wrong).design(request()).await);
    assert_eq!(e.code, ErrorCode::Unauthenticated);
    let token = rpc::ServiceToken::new(Some("s3cret")).unwrap();
    let reply = DesignerClient::with_interceptor(channel, token).design(request()).await.unwrap();
    assert!(!reply.into_inner().candidate_json.is_empty());
}
