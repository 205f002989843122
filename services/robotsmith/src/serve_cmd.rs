//! `robotsmith serve`: the services in one process (all roles by default, on one gRPC
//! port, the REST API and dashboard on 127.0.0.1:8080, with a SQLite store when no
//! database is named) or any subset of them, so that
//! `serve --services sim-worker --database-url postgres://...` on more machines adds
//! workers to a fleet. SIGTERM or Ctrl-C stops it gracefully: workers finish or give back
//! their rollouts, the orchestrator gives back its job (which resumes from its checkpoint
//! wherever it is claimed next), and the servers drain. Logs are tracing's, on stderr;
//! Prometheus metrics are served at `http://METRICS/metrics`.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use store::Queue;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Role {
    Api,
    Designer,
    Geometry,
    Render,
    Orchestrator,
    SimWorker,
}

impl Role {
    const ALL: [Role; 6] = [
        Role::Api,
        Role::Designer,
        Role::Geometry,
        Role::Render,
        Role::Orchestrator,
        Role::SimWorker,
    ];
}

#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// The roles to run, comma-separated (default: all of them).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub services: Vec<Role>,
    /// `sqlite:PATH` or `postgres://...` for the orchestrator and the workers (default:
    /// $ROBOTSMITH_DATABASE_URL, else sqlite:robotsmith.db).
    #[arg(long)]
    pub database_url: Option<String>,
    /// Where the gRPC services listen (port 0: any free port, printed on start).
    #[arg(long, default_value = "127.0.0.1:50051")]
    pub grpc: SocketAddr,
    /// Where the REST API and the dashboard listen.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub http: SocketAddr,
    /// Serve the REST API without tokens: anyone who reaches it is an admin. Only on a
    /// loopback address, and said as a warning.
    #[arg(long)]
    pub no_auth: bool,
    /// The token the services present to each other over gRPC (default:
    /// $ROBOTSMITH_SERVICE_TOKEN; none: calls go unchecked).
    #[arg(long, env = "ROBOTSMITH_SERVICE_TOKEN", hide_env_values = true)]
    pub service_token: Option<String>,
    /// Where the Prometheus metrics are served.
    #[arg(long, default_value = "127.0.0.1:9464")]
    pub metrics: SocketAddr,
    /// The designer, geometry and render services the orchestrator calls, when this process
    /// does not serve them itself (`http://host:port`).
    #[arg(long)]
    pub designer_url: Option<String>,
    #[arg(long)]
    pub geometry_url: Option<String>,
    #[arg(long)]
    pub render_url: Option<String>,
    /// Simulation workers in this process.
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
    /// This process's name in leases and logs (default: the host name and process id).
    #[arg(long)]
    pub name: Option<String>,
    /// Seconds a lease lasts without a heartbeat (rollout jobs and jobs alike).
    #[arg(long, default_value_t = 30.0)]
    pub lease_seconds: f64,
    /// On SIGTERM, seconds a worker waits for the rollout in hand to end before giving it
    /// back to the queue.
    #[arg(long, default_value_t = 10.0)]
    pub drain_seconds: f64,
    /// Where the orchestrator writes artifacts.
    #[arg(long, default_value = "artifacts")]
    pub artifacts: PathBuf,
    /// For fault tests: the orchestrator stops before the first job step of this kind
    /// (stage, design, build, keep, restore, score, record, render, done) and waits there.
    #[arg(long, hide = true, value_parser = clap::builder::PossibleValuesParser::new(pipeline::Step::KINDS))]
    pub pause_at: Option<String>,
}

fn init_logs() {
    use tracing_subscriber::EnvFilter;
    let filter =
        EnvFilter::try_from_env("ROBOTSMITH_LOG").unwrap_or_else(|_| EnvFilter::new("info"));
    let _ =
        tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}

/// Stop on SIGTERM or Ctrl-C.
async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = term.recv() => {}
                    _ = tokio::signal::ctrl_c() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

pub fn serve(args: &ServeArgs) -> anyhow::Result<()> {
    init_logs();
    let roles: Vec<Role> =
        if args.services.is_empty() { Role::ALL.to_vec() } else { args.services.clone() };
    let has = |r: Role| roles.contains(&r);
    if !(0.5..=3600.0).contains(&args.lease_seconds) {
        bail!("--lease-seconds must be within [0.5, 3600], got {}", args.lease_seconds);
    }
    if !(0.0..=3600.0).contains(&args.drain_seconds) {
        bail!("--drain-seconds must be within [0, 3600], got {}", args.drain_seconds);
    }
    if args.no_auth && !(has(Role::Api) && args.http.ip().is_loopback()) {
        bail!(
            "--no-auth is only for the api role on a loopback address (--http {}): anyone who \
             reaches it would be an admin",
            args.http
        );
    }
    if has(Role::SimWorker) && args.workers == 0 {
        bail!("--workers must be at least 1 with the sim-worker role");
    }
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let served = runtime.block_on(serve_async(args, &roles));
    // A rollout given back on shutdown may still be running on a blocking thread; its
    // result is not wanted (the job is back on the queue), so do not wait for it.
    runtime.shutdown_background();
    served
}

async fn serve_async(args: &ServeArgs, roles: &[Role]) -> anyhow::Result<()> {
    let has = |r: Role| roles.contains(&r);
    let name = args.name.clone().unwrap_or_else(|| {
        let host = std::env::var("HOSTNAME").unwrap_or_else(|_| "robotsmith".into());
        format!("{host}-{}", std::process::id())
    });
    let lease = Duration::from_secs_f64(args.lease_seconds);
    let metrics = rpc::Metrics::default();
    let needs_store = has(Role::Api) || has(Role::Orchestrator) || has(Role::SimWorker);
    let token = args.service_token.as_deref();
    let client_token = rpc::ServiceToken::new(token)?;
    let store = if needs_store {
        let url = args
            .database_url
            .clone()
            .or_else(|| std::env::var("ROBOTSMITH_DATABASE_URL").ok())
            .unwrap_or_else(|| "sqlite:robotsmith.db".into());
        let store = store::Store::connect(&url)
            .await
            .with_context(|| format!("failed to open the store at {url}"))?;
        tracing::info!(backend = store.backend_name(), "store ready, migrations applied");
        Some(store)
    } else {
        None
    };

    let listener = tokio::net::TcpListener::bind(args.grpc)
        .await
        .with_context(|| format!("failed to listen on {} for gRPC", args.grpc))?;
    let grpc_addr = listener.local_addr()?;
    let metrics_listener = tokio::net::TcpListener::bind(args.metrics)
        .await
        .with_context(|| format!("failed to listen on {} for metrics", args.metrics))?;
    let metrics_addr = metrics_listener.local_addr()?;
    let own = format!("http://{grpc_addr}");
    let url_of =
        |role: Role, given: &Option<String>, flag: &str| -> anyhow::Result<Option<String>> {
            match given {
                Some(u) => Ok(Some(u.clone())),
                None if has(role) => Ok(Some(own.clone())),
                None if role == Role::Render => Ok(None),
                None => bail!(
                    "the orchestrator needs {flag} when this process does not serve that role"
                ),
            }
        };

    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let mut tasks = tokio::task::JoinSet::new();
    let mut router = tonic::transport::Server::builder()
        .layer(tonic::service::InterceptorLayer::new(rpc::RequireToken::new(token)))
        .add_optional_service(has(Role::Designer).then(designer::DesignerService::server));
    router = router
        .add_optional_service(has(Role::Geometry).then(geometry_service::GeometryService::server))
        .add_optional_service(has(Role::Render).then(render_service::RenderService::server));
    if has(Role::Orchestrator)
        && let Some(store) = &store
    {
        let service = orchestrator::server::OrchestratorService { store: store.clone() };
        router = router.add_service(service.server());
        let clients = orchestrator::Clients::connect_lazy(
            &url_of(Role::Designer, &args.designer_url, "--designer-url")?.unwrap_or_default(),
            &url_of(Role::Geometry, &args.geometry_url, "--geometry-url")?.unwrap_or_default(),
            url_of(Role::Render, &args.render_url, "--render-url")?.as_deref(),
            client_token.clone(),
        )?;
        let options = orchestrator::OrchestratorOptions {
            lease,
            metrics: metrics.clone(),
            pause_at: args.pause_at.clone(),
            ..orchestrator::OrchestratorOptions::new(
                format!("{name}-orchestrator"),
                &args.artifacts,
            )
        };
        let o = orchestrator::Orchestrator { store: store.clone(), clients, options };
        let stop = stop_rx.clone();
        tasks.spawn(async move {
            o.run(stop).await;
            Ok::<(), anyhow::Error>(())
        });
    }
    if has(Role::SimWorker)
        && let Some(store) = &store
    {
        let counters = std::sync::Arc::new(sim_worker::Counters::default());
        let simulator = pipeline::Simulator::default();
        let service = sim_worker::server::SimulatorService {
            name: name.clone(),
            simulator: std::sync::Arc::new(simulator.clone()),
            counters: counters.clone(),
        };
        router = router.add_service(service.server());
        for i in 0..args.workers {
            let options = sim_worker::WorkerOptions {
                lease,
                drain: Duration::from_secs_f64(args.drain_seconds),
                counters: counters.clone(),
                metrics: metrics.clone(),
                simulator: simulator.clone(),
                ..sim_worker::WorkerOptions::new(format!("{name}-w{i}"))
            };
            let (store, stop) = (store.clone(), stop_rx.clone());
            tasks.spawn(async move {
                let report = sim_worker::run(store, options, stop).await?;
                tracing::info!(?report, "worker stopped");
                Ok(())
            });
        }
    }

    let mut http_addr = None;
    if has(Role::Api)
        && let Some(store) = &store
    {
        let listener = tokio::net::TcpListener::bind(args.http)
            .await
            .with_context(|| format!("failed to listen on {} for the REST API", args.http))?;
        http_addr = Some(listener.local_addr()?);
        let auth = if args.no_auth {
            eprintln!(
                "warning: --no-auth: the REST API on {} takes no tokens; anyone who reaches it \
                 is an admin",
                args.http
            );
            api::AuthMode::Open
        } else {
            api::AuthMode::Tokens
        };
        let artifacts = std::sync::Arc::new(store::LocalArtifacts::new(&args.artifacts));
        let app = api::router(api::ApiState::new(store.clone(), artifacts, auth));
        let mut api_stop = stop_rx.clone();
        tasks.spawn(async move {
            axum::serve(listener, app)
                .with_graceful_shutdown(async move {
                    let _ = api_stop.wait_for(|s| *s).await;
                })
                .await?;
            Ok(())
        });
    }

    // Metrics: the queue's depth is read from the store when scraped.
    let scrape_store = store.clone();
    let scrape_metrics = metrics.clone();
    let app = axum::Router::new().route(
        "/metrics",
        axum::routing::get(move || {
            let (store, metrics) = (scrape_store.clone(), scrape_metrics.clone());
            async move {
                if let Some(store) = &store {
                    for kind in [orchestrator::KIND, sim_worker::KIND] {
                        if let Ok(d) = store.depth(Some(kind)).await {
                            for (state, n) in [
                                ("queued", d.queued),
                                ("leased", d.leased),
                                ("done", d.done),
                                ("dead", d.dead),
                            ] {
                                metrics.set_depth(kind, state, n);
                            }
                        }
                    }
                }
                (
                    [(axum::http::header::CONTENT_TYPE, "text/plain; version=0.0.4")],
                    metrics.encode(),
                )
            }
        }),
    );
    let mut metrics_stop = stop_rx.clone();
    tasks.spawn(async move {
        axum::serve(metrics_listener, app)
            .with_graceful_shutdown(async move {
                let _ = metrics_stop.wait_for(|s| *s).await;
            })
            .await?;
        Ok(())
    });
    let mut grpc_stop = stop_rx.clone();
    tasks.spawn(async move {
        router
            .serve_with_incoming_shutdown(
                tonic::transport::server::TcpIncoming::from(listener),
                async move {
                    let _ = grpc_stop.wait_for(|s| *s).await;
                },
            )
            .await?;
        Ok(())
    });
    let names: Vec<String> = roles
        .iter()
        .map(|r| format!("{r:?}").to_lowercase().replace("simworker", "sim-worker"))
        .collect();
    // Tests and scripts read these two lines for the ports.
    println!("grpc listening on {grpc_addr}");
    println!("metrics listening on {metrics_addr}");
    if let Some(addr) = http_addr {
        println!("http listening on {addr} (dashboard: http://{addr}/)");
    }
    println!("serving {} as {name}", names.join(", "));
    use std::io::Write;
    let _ = std::io::stdout().flush();

    tokio::select! {
        _ = shutdown_signal() => tracing::info!("stopping"),
        Some(ended) = tasks.join_next() => {
            // A role ended on its own: that is an error; stop the rest.
            let _ = stop_tx.send(true);
            match ended {
                Ok(Ok(())) => bail!("a role stopped unexpectedly"),
                Ok(Err(e)) => return Err(e),
                Err(e) => bail!("a role panicked: {e}"),
            }
        }
    }
    let _ = stop_tx.send(true);
    while let Some(ended) = tasks.join_next().await {
        if let Ok(Err(e)) = ended {
            tracing::warn!(error = %e, "while stopping");
        }
    }
    if let Some(store) = store {
        store.close().await;
    }
    println!("stopped");
    Ok(())
}

#[derive(Debug, clap::Args)]
pub struct SubmitArgs {
    /// A built-in task or a task file.
    pub task: String,
    /// The orchestrator's gRPC address.
    #[arg(long, default_value = "http://127.0.0.1:50051")]
    pub orchestrator: String,
    #[command(flatten)]
    pub job: crate::run_cmd::JobArgs,
    /// An idempotency key: submitting again with it returns the first job.
    #[arg(long)]
    pub key: Option<String>,
    /// Follow the job to its end and print its result.
    #[arg(long)]
    pub wait: bool,
    /// The services' shared token (default: $ROBOTSMITH_SERVICE_TOKEN).
    #[arg(long, env = "ROBOTSMITH_SERVICE_TOKEN", hide_env_values = true)]
    pub service_token: Option<String>,
}

pub fn submit(args: &SubmitArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    runtime.block_on(async {
        use rpc::v1::orchestrator_client::OrchestratorClient;
        use rpc::v1::submit_request::Task;
        let task = if std::path::Path::new(&args.task).exists() {
            let text = std::fs::read_to_string(&args.task)
                .with_context(|| format!("failed to read {}", args.task))?;
            Task::TaskJson(text)
        } else {
            Task::Builtin(args.task.clone())
        };
        let channel = tonic::transport::Channel::from_shared(args.orchestrator.clone())
            .with_context(|| format!("--orchestrator '{}' is not a URL", args.orchestrator))?
            .connect()
            .await
            .with_context(|| format!("no orchestrator at {}", args.orchestrator))?;
        let token = rpc::ServiceToken::new(args.service_token.as_deref())?;
        let mut client = OrchestratorClient::with_interceptor(channel, token);
        let request = rpc::v1::SubmitRequest {
            task: Some(task),
            options: Some(orchestrator::options::to_rpc(&args.job.options())),
            idempotency_key: args.key.clone().unwrap_or_default(),
        };
        let reply = client.submit(request).await.map_err(rpc::RpcError::from)?.into_inner();
        println!(
            "job {} ({})",
            reply.job_id,
            if reply.created { "created" } else { "already submitted with this key" }
        );
        if !args.wait {
            return Ok(());
        }
        let mut seen = u32::MAX;
        loop {
            let job = client
                .get_job(rpc::v1::GetJobRequest { job_id: reply.job_id })
                .await
                .map_err(rpc::RpcError::from)?
                .into_inner();
            if job.generations_done != seen {
                seen = job.generations_done;
                println!(
                    "  {} / {}: generation {}/{}, best {:.3}",
                    job.state, job.stage, job.generations_done, job.generations, job.best_score
                );
            }
            match job.state.as_str() {
                "done" => {
                    println!("{}", job.result_json);
                    return Ok(());
                }
                "failed" | "canceled" => bail!("job {} {}: {}", job.job_id, job.state, job.error),
                _ => tokio::time::sleep(Duration::from_millis(500)).await,
            }
        }
    })
}
