//! The benchmark tasks: each a goal, an initial scene and a metric that scores an outcome
//! in [0, 1].

pub mod metric;

pub use metric::{MetricSpec, Outcome, Score};
