//! What a run is asked to do (`Options`) and the checks that refuse bad requests.

use serde::{Deserialize, Serialize};

use crate::error::{CmaesResult, invalid};

/// The settings of one run. Fields are public; start from `Options::default()` and set at
/// least `x0`:
///
/// ```
/// let options = cmaes::Options { x0: vec![0.5; 3], ..cmaes::Options::default() };
/// assert!(cmaes::Cmaes::new(options).is_ok());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Options {
    /// The initial mean; its length is the dimension of the problem. Must lie within
    /// `bounds` when there are bounds.
    pub x0: Vec<f64>,
    /// The initial step size, in the units of `x0` (0.3 suits a space normalised to [0, 1]).
    pub sigma0: f64,
    /// Candidates per generation (lambda). The paper's 20 by default.
    pub population: usize,
    /// `stop` says `MaxGenerations` once this many generations have been told. The paper's
    /// 50 by default.
    pub max_generations: u64,
    /// One finite `(lower, upper)` pair per coordinate, `lower <= upper`; `None` for an
    /// unbounded search.
    pub bounds: Option<Vec<(f64, f64)>>,
    /// The seed of the sampling; the same options give the same run.
    pub seed: u64,
    /// `stop` says `TolFun` once the best values of recent generations and the values of
    /// the last generation all lie within this range.
    pub tol_fun: f64,
    /// `stop` says `TolX` once every coordinate's standard deviation, and the evolution
    /// path's, is below this.
    pub tol_x: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            x0: Vec::new(),
            sigma0: 0.3,
            population: 20,
            max_generations: 50,
            bounds: None,
            seed: 0,
            tol_fun: 1e-12,
            tol_x: 1e-12,
        }
    }
}

impl Options {
    /// Checks every rule; the first one broken comes back naming its field.
    pub fn validate(&self) -> CmaesResult<()> {
        if self.x0.is_empty() {
            return invalid("x0", "must not be empty");
        }
        if let Some(i) = self.x0.iter().position(|v| !v.is_finite()) {
            return invalid(format!("x0[{i}]"), "must be finite");
        }
        if !(self.sigma0.is_finite() && self.sigma0 > 0.0) {
            return invalid("sigma0", "must be finite and positive");
        }
        if self.population < 2 {
            return invalid("population", "must be at least 2");
        }
        if !(self.tol_fun.is_finite() && self.tol_fun >= 0.0) {
            return invalid("tol_fun", "must be finite and non-negative");
        }
        if !(self.tol_x.is_finite() && self.tol_x >= 0.0) {
            return invalid("tol_x", "must be finite and non-negative");
        }
        if let Some(bounds) = &self.bounds {
            if bounds.len() != self.x0.len() {
                return invalid("bounds", "must have one (lower, upper) pair per coordinate of x0");
            }
            for (i, (&(lower, upper), &x)) in bounds.iter().zip(&self.x0).enumerate() {
                if !(lower.is_finite() && upper.is_finite()) {
                    return invalid(format!("bounds[{i}]"), "must be finite");
                }
                if lower > upper {
                    return invalid(format!("bounds[{i}]"), "lower must not exceed upper");
                }
                if !(lower..=upper).contains(&x) {
                    return invalid(format!("x0[{i}]"), "must lie within bounds");
                }
            }
        }
        Ok(())
    }
}
