//! `robotsmith bench queue`: the job queue's own cost. N rollout jobs that do nothing are
//! enqueued, then W workers (1, 2 and 4 by default) claim and complete them until none is
//! left; it prints claims per second and the queue's overhead per rollout job (a worker's
//! time in claim + complete), against Postgres (the fleet's store) or a SQLite file.

use std::time::{Duration, Instant};

use anyhow::Context;
use serde_json::json;
use store::{NewItem, Queue, Store};

#[derive(Debug, clap::Args)]
pub struct QueueArgs {
    /// `postgres://...` (a schema of its own is made and dropped) or `sqlite:PATH` (a file
    /// PATH.W per worker count W).
    #[arg(long, default_value = "postgres://postgres@127.0.0.1:5432/test")]
    database_url: String,
    /// Jobs per worker count.
    #[arg(long, default_value_t = 2000)]
    jobs: usize,
    /// Worker counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [1, 2, 4])]
    workers: Vec<usize>,
}

pub fn queue(args: &QueueArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.jobs > 0, "--jobs must be at least 1");
    anyhow::ensure!(args.workers.iter().all(|&w| w > 0), "--workers must all be at least 1");
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    runtime.block_on(async {
        println!("bench queue: {} no-op rollout jobs per run on {}", args.jobs, args.database_url);
        println!("{:>8} {:>12} {:>16} {:>10}", "workers", "claims/s", "overhead ms/job", "seconds");
        for &workers in &args.workers {
            let schema = format!("bench_queue_{}_{workers}", std::process::id());
            let postgres = args.database_url.starts_with("postgres");
            let store = if postgres {
                Store::connect_with(&args.database_url, Some(&schema)).await
            } else {
                // A file per run, so that each starts empty.
                let path = args.database_url.trim_start_matches("sqlite:");
                let file = format!("{path}.{workers}");
                let _ = std::fs::remove_file(&file);
                Store::connect(&format!("sqlite:{file}")).await
            }
            .with_context(|| format!("connecting to {}", args.database_url))?;
            let jobs: Vec<NewItem> =
                (0..args.jobs).map(|i| NewItem::new("bench", json!({ "i": i }))).collect();
            for chunk in jobs.chunks(500) {
                store.enqueue(chunk).await?;
            }
            let started = Instant::now();
            let tasks: Vec<_> = (0..workers)
                .map(|w| {
                    let store = store.clone();
                    tokio::spawn(async move {
                        let mut done = 0usize;
                        let name = format!("bench-{w}");
                        while let Some(lease) =
                            store.claim("bench", &name, Duration::from_secs(60)).await?
                        {
                            store.complete(&lease, &json!({ "score": 0.0 })).await?;
                            done += 1;
                        }
                        anyhow::Ok(done)
                    })
                })
                .collect();
            let mut done = 0;
            for t in tasks {
                done += t.await??;
            }
            let seconds = started.elapsed().as_secs_f64();
            anyhow::ensure!(done == args.jobs, "{done} of {} jobs were done", args.jobs);
            let depth = store.depth(Some("bench")).await?;
            anyhow::ensure!(
                depth.done as usize == args.jobs,
                "the queue counts {} done",
                depth.done
            );
            println!(
                "{workers:>8} {:>12.0} {:>16.2} {seconds:>10.2}",
                done as f64 / seconds,
                seconds * workers as f64 * 1e3 / done as f64,
            );
            store.close().await;
            if postgres {
                Store::drop_schema(&args.database_url, &schema).await?;
            }
        }
        println!(
            "goal (issue 8): at least 500 claims/s and under 5 ms of queue overhead per rollout job"
        );
        Ok(())
    })
}
