//! The `robotsmith` binary: the command line over the cores (run, tool build, schema,
//! simulation, rendering, benchmarks, the model endpoint's doctor, the store's migrations,
//! the services and submitting to them, and the REST API's tokens).

mod bench;
mod bench_fluid;
mod bench_queue;
mod bench_render;
mod bench_rollouts;
mod bench_tasks;
mod model_cmd;
mod progress;
mod render_cmd;
mod run_cmd;
mod serve_cmd;
mod sim_cmd;
mod token_cmd;
mod tool_cmd;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "robotsmith", version, about = "Design, build and optimise tools for robots")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Design, plan and optimise a tool for a task, and write the run's artifacts.
    Run(run_cmd::RunArgs),
    /// Tool designs: build them into meshes, print their schema and parameters.
    #[command(subcommand)]
    Tool(ToolCommand),
    /// Simulation: run action lists on scenes.
    #[command(subcommand)]
    Sim(SimCommand),
    /// Pictures: a tool or a scene from the five named views, and a contact sheet.
    #[command(subcommand)]
    Render(RenderCommand),
    /// Benchmarks that print their figures.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Check the model endpoint configuration: one small call per agent role.
    Doctor,
    /// Run the services: designer, geometry, render, orchestrator and sim workers (all by
    /// default, in this process), over gRPC, with the store and the job queue.
    Serve(serve_cmd::ServeArgs),
    /// Submit a task to a running orchestrator and, with --wait, follow it to the end.
    Submit(serve_cmd::SubmitArgs),
    /// The REST API's bearer tokens: create (the secret is printed once), list, revoke.
    #[command(subcommand)]
    Token(token_cmd::TokenCommand),
    /// Apply the store's migrations to a database (SQLite file or Postgres).
    Migrate {
        /// `sqlite:PATH` or `postgres://...` (default: $ROBOTSMITH_DATABASE_URL, else
        /// sqlite:robotsmith.db).
        #[arg(long)]
        database_url: Option<String>,
    },
}

#[derive(Debug, Subcommand)]
enum ToolCommand {
    /// Build a design into tool.stl, tool.obj, tool.glb, tool.urdf and report.json in DIR.
    Build {
        design: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        options: tool_cmd::BuildArgs,
    },
    /// Print the JSON Schema of a tool design.
    Schema,
    /// Print a design's optimisable parameters with their bounds.
    Params { design: PathBuf },
}

#[derive(Debug, Subcommand)]
enum SimCommand {
    /// Run ACTIONS on SCENE; print each action's status and the final poses.
    Run(sim_cmd::RunArgs),
    /// Roll out a method's starting candidate on a task once; print its score and cost.
    Task(sim_cmd::TaskArgs),
}

#[derive(Debug, Subcommand)]
enum RenderCommand {
    /// Build a design and render it standing on the ground.
    Tool(render_cmd::ToolArgs),
    /// Render a scene, with a tool placed in it. Task files come later (issue 6): SCENE is
    /// a sim scene file for now, such as assets/scenes/pick_and_place.scene.json.
    Scene(render_cmd::SceneArgs),
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Build the funnel design and time each stage (single-threaded).
    Geometry(bench::GeometryArgs),
    /// Step the Genesis anchor's rigid scene (the arm sweeping beside four boxes).
    Rigid(bench::RigidArgs),
    /// Press a plate into dough and liquid cubes of 5k to 80k particles.
    Mpm(bench::MpmArgs),
    /// The particle fluid: a dam break and a pour through a funnel, at 4 and 8 mm.
    Fluid(bench_fluid::FluidArgs),
    /// Render the funnel's five views at 512 x 512 and a 20k-particle scene.
    Render(bench_render::RenderArgs),
    /// The paper's evaluation protocol over the nine tasks (Table 1 layout).
    Tasks(bench_tasks::TasksArgs),
    /// Claims per second and queue overhead per no-op rollout job, with 1, 2 and 4 workers.
    Queue(bench_queue::QueueArgs),
    /// One rollout per task (the offline start and a search candidate) split by stage, and
    /// the paper's search budget projected onto this machine.
    Rollouts(bench_rollouts::RolloutsArgs),
}

/// `robotsmith migrate`: connect (which applies what is missing) and say what is there.
fn migrate(url: Option<String>) -> anyhow::Result<()> {
    let url = url
        .or_else(|| std::env::var("ROBOTSMITH_DATABASE_URL").ok())
        .unwrap_or_else(|| "sqlite:robotsmith.db".into());
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    runtime.block_on(async {
        let store = store::Store::connect(&url).await?;
        println!("{}: migrations applied ({} backend)", url, store.backend_name());
        store.close().await;
        Ok(())
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run_cmd::run(&args),
        Command::Tool(ToolCommand::Build { design, out, options }) => {
            tool_cmd::build(&design, &out, &options)
        }
        Command::Tool(ToolCommand::Schema) => tool_cmd::schema(),
        Command::Tool(ToolCommand::Params { design }) => tool_cmd::params(&design),
        Command::Sim(SimCommand::Run(args)) => sim_cmd::run(&args),
        Command::Sim(SimCommand::Task(args)) => sim_cmd::task(&args),
        Command::Render(RenderCommand::Tool(args)) => render_cmd::tool(&args),
        Command::Render(RenderCommand::Scene(args)) => render_cmd::scene(&args),
        Command::Bench(BenchCommand::Geometry(args)) => bench::geometry(&args),
        Command::Bench(BenchCommand::Rigid(args)) => bench::rigid(&args),
        Command::Bench(BenchCommand::Mpm(args)) => bench::mpm(&args),
        Command::Bench(BenchCommand::Fluid(args)) => bench_fluid::fluid(&args),
        Command::Bench(BenchCommand::Render(args)) => bench_render::render(&args),
        Command::Bench(BenchCommand::Tasks(args)) => bench_tasks::tasks(&args),
        Command::Bench(BenchCommand::Queue(args)) => bench_queue::queue(&args),
        Command::Bench(BenchCommand::Rollouts(args)) => bench_rollouts::rollouts(&args),
        Command::Doctor => model_cmd::doctor(),
        Command::Migrate { database_url } => migrate(database_url),
        Command::Serve(args) => serve_cmd::serve(&args),
        Command::Submit(args) => serve_cmd::submit(&args),
        Command::Token(command) => token_cmd::token(&command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
