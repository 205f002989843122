//! Postgres restarted in the middle of a job: the orchestrator and the workers wait for it,
//! reconnect, and the job finishes with the scores of an uninterrupted search, each
//! candidate once. This restarts the machine's shared Postgres, so it runs alone, after the
//! other tests (the nextest profile `pg-restart`; the others' profiles leave it out).
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

mod support;

use std::process::Command;
use std::time::Duration;

use store::{ItemState, Records};
use support::{Schema, queue_rows, rt, serve, wait_for};

/// When the Postgres server started, as it says.
fn started_at() -> String {
    let out = Command::new("psql")
        .args([&support::postgres_url(), "-At", "-c", "SELECT pg_postmaster_start_time()"])
        .output()
        .expect("psql runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

fn restart_postgres() {
    let versions = std::fs::read_dir("/etc/postgresql").expect("a Debian Postgres cluster");
    let mut versions: Vec<String> =
        versions.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into()).collect();
    versions.sort_by_key(|v| v.parse::<u32>().unwrap_or(0));
    let version = versions.pop().unwrap();
    let args = ["--skip-systemctl-redirect", version.as_str(), "main", "restart"];
    let root = Command::new("id").arg("-u").output().unwrap().stdout == b"0\n";
    let status = if root {
        Command::new("pg_ctlcluster").args(args).status()
    } else {
        Command::new("sudo").arg("-n").arg("pg_ctlcluster").args(args).status()
    };
    assert!(status.unwrap().success(), "pg_ctlcluster restart failed");
}

#[test]
fn postgres_restarted_mid_job_the_services_reconnect_and_the_job_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let schema = Schema::new("pgrestart");
    let reference = std::thread::spawn(|| support::reference("reach", 1, 2, 7));
    let all = serve(
        d,
        "all",
        &[
            "--services",
            "designer,geometry,orchestrator,sim-worker",
            "--workers",
            "2",
            "--database-url",
            &schema.url,
            "--lease-seconds",
            "5",
        ],
    );
    let job = support::submit(
        &all.grpc,
        "reach",
        &["--generations", "1", "--population", "2", "--seed", "7", "--no-render"],
    );
    let store = schema.store();
    wait_for("a rollout to be running", Duration::from_secs(300), || {
        queue_rows(&store).iter().any(|r| r.kind == "rollout" && r.state == ItemState::Leased)
    });
    let before = started_at();
    restart_postgres();
    assert_ne!(started_at(), before, "Postgres was restarted");
    let row = support::wait_done(&store, job, Duration::from_secs(900));
    let (initial, best) = reference.join().unwrap();
    let result = row.result.unwrap();
    assert_eq!(result["initial_score"]["p"].as_f64(), Some(initial));
    assert_eq!(result["best_score"]["p"].as_f64(), Some(best));
    let candidates = rt().block_on(store.candidates(job, 0)).unwrap();
    assert_eq!(candidates.len(), 2);
    assert!(candidates.iter().all(|c| c.status == "scored"));
    let rollouts: Vec<_> = queue_rows(&store).into_iter().filter(|r| r.kind == "rollout").collect();
    assert_eq!(rollouts.len(), 3);
    assert!(rollouts.iter().all(|r| r.state == ItemState::Done));
    let logs = all.logs();
    assert!(all.terminate(Duration::from_secs(30)).success(), "{logs}");
}
