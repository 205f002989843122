//! CMA-ES (Hansen's (mu/mu_w, lambda)-CMA-ES) with an ask/tell interface, box bounds by
//! repair and penalty, and a serialisable state from which a run resumes bit for bit.
//!
//! The optimiser minimises. It never evaluates anything itself: `ask` hands out a whole
//! generation, the caller evaluates it (in parallel if it likes) and `tell`s the values.
//! Same options and values, same run: the generator is seeded and ours, and the arithmetic
//! avoids anything whose result depends on the CPU (no runtime-dispatched SIMD kernels,
//! `libm` for logarithms and exponentials).

mod bounds;
mod error;
mod es;
mod options;
mod rng;
mod strategy;

pub use error::{CmaesError, CmaesResult};
pub use es::{Best, Cmaes, State, StopReason};
pub use options::Options;
