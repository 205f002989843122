//! The services' Prometheus metrics, one registry a process: rollouts finished, results
//! refused as stale, lease expiries put back, the queue's depth by state (read when
//! scraped) and how long each CMA-ES generation took end to end.

use std::sync::Arc;

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct StateLabel {
    pub kind: String,
    pub state: String,
}

/// Handles to the metrics; clones share them.
#[derive(Debug, Clone)]
pub struct Metrics {
    registry: Arc<Registry>,
    pub rollouts: Counter,
    pub stale_results: Counter,
    pub lease_expiries: Counter,
    pub queue_depth: Family<StateLabel, Gauge>,
    pub generation_seconds: Histogram,
    pub jobs_finished: Counter,
}

impl Default for Metrics {
    fn default() -> Metrics {
        let mut registry = Registry::with_prefix("robotsmith");
        let rollouts = Counter::default();
        let stale_results = Counter::default();
        let lease_expiries = Counter::default();
        let jobs_finished = Counter::default();
        let queue_depth = Family::<StateLabel, Gauge>::default();
        let generation_seconds = Histogram::new(exponential_buckets(0.05, 2.0, 16));
        registry.register("rollouts", "Rollout jobs completed by this process", rollouts.clone());
        registry.register(
            "stale_results",
            "Rollout results refused because the worker's lease had been lost",
            stale_results.clone(),
        );
        registry.register(
            "lease_expiries",
            "Expired leases put back on the queue by this process",
            lease_expiries.clone(),
        );
        registry.register(
            "jobs_finished",
            "Jobs this process ran to the end",
            jobs_finished.clone(),
        );
        registry.register("queue_depth", "Queue items by kind and state", queue_depth.clone());
        registry.register(
            "generation_seconds",
            "Seconds from a generation's ask to its recorded checkpoint",
            generation_seconds.clone(),
        );
        Metrics {
            registry: Arc::new(registry),
            rollouts,
            stale_results,
            lease_expiries,
            queue_depth,
            generation_seconds,
            jobs_finished,
        }
    }
}

impl Metrics {
    /// The text exposition format.
    pub fn encode(&self) -> String {
        let mut out = String::new();
        if let Err(e) = prometheus_client::encoding::text::encode(&mut out, &self.registry) {
            out = format!("# the metrics did not encode: {e}\n");
        }
        out
    }

    pub fn set_depth(&self, kind: &str, state: &str, n: u64) {
        let label = StateLabel { kind: kind.into(), state: state.into() };
        self.queue_depth.get_or_create(&label).set(n as i64);
    }
}
