//! Helpers for the tests that run the services as separate processes: start `robotsmith
//! serve` with some roles and read its ports, signal it, give each test a Postgres schema
//! of its own, look at the store, and score the reference run in process.
#![allow(dead_code, clippy::unwrap_used)] // each test file uses some of these

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub mod webdriver;

pub const POSTGRES: &str = "postgres://postgres@127.0.0.1:5432/test";

pub fn postgres_url() -> String {
    std::env::var("ROBOTSMITH_TEST_POSTGRES").unwrap_or_else(|_| POSTGRES.into())
}

/// A Postgres schema for one test (created now, dropped on drop) and the URL that puts
/// every connection of a process in it.
#[derive(Debug)]
pub struct Schema {
    pub name: String,
    pub url: String,
}

impl Schema {
    pub fn new(prefix: &str) -> Schema {
        let name = format!("{prefix}_{}", std::process::id());
        rt().block_on(async {
            store::Store::drop_schema(&postgres_url(), &name).await.unwrap();
            store::Store::connect_with(&postgres_url(), Some(&name))
                .await
                .unwrap_or_else(|e| panic!("Postgres at {} is required: {e}", postgres_url()))
                .close()
                .await;
        });
        let url = format!("{}?options[search_path]={name}", postgres_url());
        Schema { name, url }
    }

    pub fn store(&self) -> store::Store {
        rt().block_on(store::Store::connect(&self.url)).unwrap()
    }
}

impl Drop for Schema {
    fn drop(&mut self) {
        let _ = rt().block_on(store::Store::drop_schema(&postgres_url(), &self.name));
    }
}

/// One runtime for the whole test binary: the store's pool lives on it between calls.
pub fn rt() -> &'static tokio::runtime::Runtime {
    static RT: std::sync::OnceLock<tokio::runtime::Runtime> = std::sync::OnceLock::new();
    RT.get_or_init(|| {
        tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap()
    })
}

/// A `robotsmith serve` process, killed when dropped.
#[derive(Debug)]
pub struct Served {
    pub child: Child,
    /// `http://127.0.0.1:PORT` of its gRPC services, and its metrics address.
    pub grpc: String,
    pub metrics: String,
    /// `http://127.0.0.1:PORT` of its REST API, when it serves the api role.
    pub http: Option<String>,
    /// Its stderr (the logs).
    pub log: PathBuf,
}

pub fn robotsmith() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_robotsmith"));
    c.env("XDG_RUNTIME_DIR", "/tmp").env("ROBOTSMITH_LOG", "info");
    c
}

/// Start `robotsmith serve ARGS` on free ports and wait for it to say where it listens.
pub fn serve(dir: &Path, label: &str, args: &[&str]) -> Served {
    let log = dir.join(format!("{label}.log"));
    let mut child = robotsmith()
        .current_dir(dir)
        .arg("serve")
        .args(["--grpc", "127.0.0.1:0", "--metrics", "127.0.0.1:0", "--http", "127.0.0.1:0"])
        .args(["--name", label])
        .args(["--artifacts", &dir.join("artifacts").display().to_string()])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("robotsmith serve starts");
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let (mut grpc, mut metrics, mut http) = (None, None, None);
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let Ok(line) = rx.recv_timeout(left) else {
            let text = std::fs::read_to_string(&log).unwrap_or_default();
            panic!("{label} did not start: {text}");
        };
        if let Some(a) = line.strip_prefix("grpc listening on ") {
            grpc = Some(format!("http://{a}"));
        }
        if let Some(a) = line.strip_prefix("metrics listening on ") {
            metrics = Some(a.to_string());
        }
        if let Some(a) = line.strip_prefix("http listening on ") {
            http = a.split(' ').next().map(|a| format!("http://{a}"));
        }
        // The last of the start-up lines.
        if line.starts_with("serving ") {
            break;
        }
    }
    Served { child, grpc: grpc.unwrap(), metrics: metrics.unwrap(), http, log }
}

impl Served {
    pub fn signal(&self, signal: &str) {
        let ok = Command::new("kill")
            .args(["-s", signal, &self.child.id().to_string()])
            .status()
            .unwrap()
            .success();
        assert!(ok, "kill -s {signal} failed");
    }

    pub fn logs(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// `GET /metrics`, by hand over a socket.
    pub fn scrape(&self) -> String {
        let mut s = std::net::TcpStream::connect(&self.metrics).unwrap();
        write!(s, "GET /metrics HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").unwrap();
        let mut out = String::new();
        s.read_to_string(&mut out).unwrap();
        out
    }

    /// SIGTERM, and wait for a graceful end (at most `within`).
    pub fn terminate(mut self, within: Duration) -> std::process::ExitStatus {
        self.signal("TERM");
        let deadline = Instant::now() + within;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(Instant::now() < deadline, "did not stop within {within:?}: {}", self.logs());
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The value of a metric line (`NAME VALUE`, labels included in NAME).
pub fn metric(scraped: &str, name: &str) -> Option<f64> {
    scraped.lines().find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.trim().parse().ok())
}

/// Wait until `check` holds (polling), or fail saying what was awaited.
pub fn wait_for(what: &str, within: Duration, mut check: impl FnMut() -> bool) {
    let deadline = Instant::now() + within;
    while !check() {
        assert!(Instant::now() < deadline, "gave up waiting for {what}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Every queue row of a fresh store (ids start at 1 there).
pub fn queue_rows(store: &store::Store) -> Vec<store::QueueItem> {
    use store::Queue;
    rt().block_on(async {
        let mut rows = Vec::new();
        let mut id = 1;
        let mut misses = 0;
        while misses < 5 {
            match store.job(id).await {
                Ok(Some(row)) => {
                    rows.push(row);
                    misses = 0;
                }
                _ => misses += 1,
            }
            id += 1;
        }
        rows
    })
}

/// Submit a built-in task through `robotsmith submit` and return its job id.
pub fn submit(orchestrator: &str, task: &str, extra: &[&str]) -> i64 {
    let out = robotsmith()
        .args(["submit", task, "--orchestrator", orchestrator])
        .args(extra)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "submit failed: {text}{}", String::from_utf8_lossy(&out.stderr));
    text.split_whitespace().nth(1).and_then(|n| n.parse().ok()).unwrap()
}

/// The job's row once it has ended.
pub fn wait_done(store: &store::Store, job_id: i64, within: Duration) -> store::TaskRow {
    use store::Records;
    let mut last = None;
    wait_for(&format!("job {job_id} to end"), within, || {
        let row = rt().block_on(store.job_record(job_id)).ok().flatten();
        let ended = row.as_ref().is_some_and(|r| matches!(r.state.as_str(), "done" | "failed"));
        last = row;
        ended
    });
    let row = last.unwrap();
    assert_eq!(row.state, "done", "the job failed: {:?}", row.error);
    row
}

/// The same search in this process (what `robotsmith run` does for a task without MPM):
/// the start's score and the best score.
pub fn reference(task: &str, generations: usize, population: usize, seed: u64) -> (f64, f64) {
    let task = tasks::TaskSpec::builtin(task).unwrap();
    let start = pipeline::start(&task, pipeline::Method::Ours, &tool::BuildOptions::default())
        .unwrap()
        .candidate;
    let options = pipeline::OptimiseOptions {
        generations,
        population,
        seed,
        ..pipeline::OptimiseOptions::default()
    };
    let sim = pipeline::Simulator::default();
    let result = pipeline::optimise(&task, &start, &sim, &options, &mut |_, _| {}).unwrap();
    (result.initial.score.p, result.best_evaluation.score.p)
}
