//! The optimiser: `Cmaes` with ask/tell, its serialisable `State`, and the stopping rules.

use std::cmp::Ordering;

use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

use crate::bounds;
use crate::error::{CmaesError, CmaesResult, invalid};
use crate::options::Options;
use crate::rng::Rng;
use crate::strategy::Strategy;

/// The condition number of C beyond which `stop` says `ConditionCov` (the tutorial's 1e14).
const MAX_CONDITION: f64 = 1e14;
/// `stop` says `TolUpSigma` once sigma times the largest axis of C has grown this many
/// times past sigma0: the function is probably unbounded below, or flat.
const MAX_SIGMA_GROWTH: f64 = 1e20;

/// The best candidate told so far: the point evaluated (inside the bounds) and its value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Best {
    /// The point evaluated, inside the bounds.
    pub x: Vec<f64>,
    /// Its value, always finite.
    pub f: f64,
    /// The generation it was told in, counting from 0.
    pub generation: u64,
}

/// Why a run should stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// `Options::max_generations` generations have been told.
    MaxGenerations,
    /// The values have stopped changing by more than `Options::tol_fun`.
    TolFun,
    /// The distribution is narrower than `Options::tol_x` in every coordinate.
    TolX,
    /// C has become too ill-conditioned to sample reliably.
    ConditionCov,
    /// The step size has grown without bound.
    TolUpSigma,
}

/// Everything a run is: its options, the distribution, the evolution paths, the
/// decomposition of C in use, the generator and the candidates asked for but not yet told.
/// `serde_json` (with `float_roundtrip`) writes and reads it exactly, and
/// `Cmaes::from_state` continues it bit for bit. Treat it as opaque; `from_state` checks
/// every field, so an edited one is refused rather than trusted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct State {
    options: Options,
    /// Generations told so far.
    generation: u64,
    evaluations: u64,
    mean: Vec<f64>,
    sigma: f64,
    /// C, row-major n x n, exactly symmetric.
    cov: Vec<f64>,
    /// The eigenvectors of C as of `eigen_generation`, as columns of a row-major n x n
    /// matrix. Sampling uses this decomposition until the next one (the tutorial's lazy
    /// update), so it is state, not something to recompute from `cov`.
    basis: Vec<f64>,
    /// The square roots of C's eigenvalues as of `eigen_generation`.
    scales: Vec<f64>,
    eigen_generation: u64,
    p_sigma: Vec<f64>,
    p_c: Vec<f64>,
    rng: Rng,
    /// The standard normal vectors z of the generation asked for and not yet told; a
    /// candidate is `mean + sigma * basis * (scales .* z)`.
    pending: Option<Vec<Vec<f64>>>,
    best: Option<Best>,
    /// The best finite value of each recent generation, oldest first, for `TolFun`.
    history: Vec<f64>,
    /// max - min of the last told generation's finite values.
    last_spread: Option<f64>,
}

/// CMA-ES, minimising. Callers that maximise a score P minimise `-P` or `1 - P`.
///
/// ```
/// use cmaes::{Cmaes, Options};
/// let mut es = Cmaes::new(Options {
///     x0: vec![0.5, 0.5],
///     bounds: Some(vec![(0.0, 1.0); 2]),
///     max_generations: 200,
///     ..Options::default()
/// })?;
/// while es.stop().is_none() {
///     let xs = es.ask(); // all of a generation at once: evaluate them in parallel if you like
///     let fs: Vec<f64> = xs.iter().map(|x| (x[0] - 0.2).powi(2) + (x[1] - 1.0).powi(2)).collect();
///     es.tell(&fs)?;
/// }
/// let best = es.best().expect("a generation was told");
/// assert!((best.x[0] - 0.2).abs() < 1e-4 && best.x[1] == 1.0);
/// # Ok::<(), cmaes::CmaesError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Cmaes {
    state: State,
    strategy: Strategy,
}

impl Cmaes {
    /// A new run at `options.x0` with step size `options.sigma0` and C = I.
    pub fn new(options: Options) -> CmaesResult<Self> {
        options.validate()?;
        let n = options.x0.len();
        let mut identity = vec![0.0; n * n];
        for i in 0..n {
            identity[i * n + i] = 1.0;
        }
        let state = State {
            generation: 0,
            evaluations: 0,
            mean: options.x0.clone(),
            sigma: options.sigma0,
            cov: identity.clone(),
            basis: identity,
            scales: vec![1.0; n],
            eigen_generation: 0,
            p_sigma: vec![0.0; n],
            p_c: vec![0.0; n],
            rng: Rng::seeded(options.seed),
            pending: None,
            best: None,
            history: Vec::new(),
            last_spread: None,
            options,
        };
        let strategy = Strategy::new(n, state.options.population);
        Ok(Self { state, strategy })
    }

    /// Continues a run from `state()`, checking every field first.
    pub fn from_state(state: State) -> CmaesResult<Self> {
        state.options.validate()?;
        let strategy = Strategy::new(state.options.x0.len(), state.options.population);
        check_state(&state, &strategy)?;
        Ok(Self { state, strategy })
    }

    /// A copy of everything the run is, to serialise and resume with `from_state`.
    pub fn state(&self) -> State {
        self.state.clone()
    }

    /// The candidates of the current generation, `population` of them, inside the bounds.
    /// Asking again before `tell` gives the same candidates.
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        if self.state.pending.is_none() {
            let (n, lambda) = (self.strategy.n, self.strategy.lambda);
            let rng = &mut self.state.rng;
            let zs = (0..lambda).map(|_| (0..n).map(|_| rng.normal()).collect()).collect();
            self.state.pending = Some(zs);
        }
        let zs = self.state.pending.as_deref().unwrap_or_default();
        zs.iter().map(|z| self.evaluated_point(&self.sample(z))).collect()
    }

    /// Tells the values of the candidates `ask` gave, in their order, and updates the
    /// distribution. A NaN or infinite value (either sign) ranks below every finite one
    /// and never enters the state; a generation with no finite value moves nothing.
    pub fn tell(&mut self, fitness: &[f64]) -> CmaesResult<()> {
        let Some(zs) = self.state.pending.take() else {
            return Err(CmaesError::TellWithoutAsk);
        };
        if fitness.len() != zs.len() {
            let expected = zs.len();
            self.state.pending = Some(zs);
            return Err(CmaesError::WrongFitnessCount { expected, got: fitness.len() });
        }
        let generation = self.state.generation;
        self.state.generation += 1;
        self.state.evaluations += zs.len() as u64;

        let xs: Vec<Vec<f64>> = zs.iter().map(|z| self.sample(z)).collect();
        let finite: Vec<f64> = fitness.iter().copied().filter(|f| f.is_finite()).collect();
        if finite.is_empty() {
            self.state.last_spread = None;
            return Ok(());
        }
        self.record(&xs, fitness, &finite, generation);

        // Rank: finite values (penalised outside the box) first, then the rest in order.
        let keys: Vec<f64> = match &self.state.options.bounds {
            None => fitness.to_vec(),
            Some(b) => {
                let mean_variance = self.mean_variance();
                let gamma = bounds::penalty_weight(&finite, self.state.sigma, mean_variance);
                xs.iter()
                    .zip(fitness)
                    .map(|(x, &f)| f + gamma * bounds::distance_squared(x, &bounds::repair(x, b)))
                    .collect()
            }
        };
        let mut order: Vec<usize> = (0..keys.len()).collect();
        order.sort_by(|&a, &b| match (fitness[a].is_finite(), fitness[b].is_finite()) {
            (true, true) => keys[a].total_cmp(&keys[b]),
            (true, false) => Ordering::Less,
            (false, true) => Ordering::Greater,
            (false, false) => Ordering::Equal,
        });
        self.update(&zs, &order, generation);
        Ok(())
    }

    /// Why the run should stop, or `None` to go on.
    pub fn stop(&self) -> Option<StopReason> {
        let s = &self.state;
        let o = &s.options;
        let n = self.strategy.n;
        if s.history.len() >= self.strategy.history_len {
            let (lo, hi) = min_max(&s.history);
            if hi - lo < o.tol_fun && s.last_spread.is_some_and(|r| r < o.tol_fun) {
                return Some(StopReason::TolFun);
            }
        }
        let widest = (0..n).map(|i| s.cov[i * n + i]).fold(0.0, f64::max).sqrt();
        if s.sigma * widest < o.tol_x && s.p_c.iter().all(|p| s.sigma * p.abs() < o.tol_x) {
            return Some(StopReason::TolX);
        }
        let (lo, hi) = min_max(&s.scales);
        if hi * hi > MAX_CONDITION * lo * lo {
            return Some(StopReason::ConditionCov);
        }
        if s.sigma * hi > MAX_SIGMA_GROWTH * o.sigma0 {
            return Some(StopReason::TolUpSigma);
        }
        if s.generation >= o.max_generations {
            return Some(StopReason::MaxGenerations);
        }
        None
    }

    /// The best candidate told so far (smallest finite value; the first of equals).
    pub fn best(&self) -> Option<&Best> {
        self.state.best.as_ref()
    }

    /// The mean of the sampling distribution. With bounds it may lie a little outside
    /// the box; `best` is always inside.
    pub fn mean(&self) -> &[f64] {
        &self.state.mean
    }

    /// The current step size.
    pub fn sigma(&self) -> f64 {
        self.state.sigma
    }

    /// Generations told so far.
    pub fn generation(&self) -> u64 {
        self.state.generation
    }

    /// Fitness values told so far.
    pub fn evaluations(&self) -> u64 {
        self.state.evaluations
    }

    /// The options the run was started with.
    pub fn options(&self) -> &Options {
        &self.state.options
    }

    /// The covariance matrix C, row-major n x n (the distribution's is `sigma^2 C`).
    pub fn covariance(&self) -> &[f64] {
        &self.state.cov
    }

    /// `basis * (scales .* z)`: a sample of N(0, C) as of the last decomposition.
    fn step(&self, z: &[f64]) -> Vec<f64> {
        let n = self.strategy.n;
        let s = &self.state;
        (0..n).map(|i| (0..n).map(|j| s.basis[i * n + j] * (s.scales[j] * z[j])).sum()).collect()
    }

    /// The unrepaired candidate `mean + sigma * step(z)`.
    fn sample(&self, z: &[f64]) -> Vec<f64> {
        let s = &self.state;
        self.step(z).iter().zip(&s.mean).map(|(y, m)| m + s.sigma * y).collect()
    }

    fn evaluated_point(&self, x: &[f64]) -> Vec<f64> {
        match &self.state.options.bounds {
            Some(b) => bounds::repair(x, b),
            None => x.to_vec(),
        }
    }

    fn mean_variance(&self) -> f64 {
        let n = self.strategy.n;
        (0..n).map(|i| self.state.cov[i * n + i]).sum::<f64>() / n as f64
    }

    /// Best-so-far and the values `TolFun` reads.
    fn record(&mut self, xs: &[Vec<f64>], fitness: &[f64], finite: &[f64], generation: u64) {
        let mut best: Option<usize> = None;
        for (k, &f) in fitness.iter().enumerate() {
            if f.is_finite() && best.is_none_or(|b| f < fitness[b]) {
                best = Some(k);
            }
        }
        let Some(k) = best else { return };
        let f = fitness[k];
        if self.state.best.as_ref().is_none_or(|b| f < b.f) {
            let x = self.evaluated_point(&xs[k]);
            self.state.best = Some(Best { x, f, generation });
        }
        let (lo, hi) = min_max(finite);
        self.state.last_spread = Some(hi - lo);
        self.state.history.push(f);
        let excess = self.state.history.len().saturating_sub(self.strategy.history_len);
        self.state.history.drain(..excess);
    }

    /// The tutorial's update of mean, paths, step size and C from the ranked samples.
    fn update(&mut self, zs: &[Vec<f64>], order: &[usize], generation: u64) {
        let st = &self.strategy;
        let n = st.n;
        let ys: Vec<Vec<f64>> =
            order[..st.weights.len()].iter().map(|&k| self.step(&zs[k])).collect();
        let mut y_w = vec![0.0; n];
        let mut z_w = vec![0.0; n];
        for ((&k, y), &w) in order.iter().zip(&ys).zip(&st.weights) {
            for i in 0..n {
                y_w[i] += w * y[i];
                z_w[i] += w * zs[k][i];
            }
        }
        let s = &mut self.state;
        for (m, y) in s.mean.iter_mut().zip(&y_w) {
            *m += s.sigma * y;
        }

        // C^(-1/2) y_w = B D^-1 B^T B D z_w = B z_w, with the decomposition that sampled.
        let c_sigma = st.c_sigma;
        let ps_gain = (c_sigma * (2.0 - c_sigma) * st.mu_eff).sqrt();
        for i in 0..n {
            let bz: f64 = (0..n).map(|j| s.basis[i * n + j] * z_w[j]).sum();
            s.p_sigma[i] = (1.0 - c_sigma) * s.p_sigma[i] + ps_gain * bz;
        }
        let ps_norm = s.p_sigma.iter().map(|p| p * p).sum::<f64>().sqrt();
        let decay = 1.0 - libm::pow(1.0 - c_sigma, 2.0 * (generation + 1) as f64);
        let h_sigma = ps_norm / decay.sqrt() < (1.4 + 2.0 / (n as f64 + 1.0)) * st.chi_n;

        let c_c = st.c_c;
        let pc_gain = if h_sigma { (c_c * (2.0 - c_c) * st.mu_eff).sqrt() } else { 0.0 };
        for (p, y) in s.p_c.iter_mut().zip(&y_w) {
            *p = (1.0 - c_c) * *p + pc_gain * y;
        }

        // With h_sigma stalled, the rank-one term lost (1 - h) c_c (2 - c_c) of p_c's
        // variance; the tutorial gives it back to C's decay.
        let lost = if h_sigma { 0.0 } else { c_c * (2.0 - c_c) };
        let keep = 1.0 - st.c_1 - st.c_mu + st.c_1 * lost;
        for i in 0..n {
            for j in 0..n {
                let rank_mu: f64 = ys.iter().zip(&st.weights).map(|(y, w)| w * (y[i] * y[j])).sum();
                s.cov[i * n + j] =
                    keep * s.cov[i * n + j] + st.c_1 * (s.p_c[i] * s.p_c[j]) + st.c_mu * rank_mu;
            }
        }

        // pycma's cap: sigma grows at most e-fold a generation.
        let exponent = (c_sigma / st.d_sigma * (ps_norm / st.chi_n - 1.0)).min(1.0);
        s.sigma *= libm::exp(exponent);

        if (s.generation - s.eigen_generation) as f64 > st.eigen_interval {
            self.decompose();
        }
    }

    /// Replaces the decomposition in use by C's own. On failure (which needs a C that is
    /// not finite) the old one stays.
    fn decompose(&mut self) {
        let n = self.strategy.n;
        let s = &mut self.state;
        if !s.cov.iter().all(|c| c.is_finite()) {
            return;
        }
        let c = DMatrix::from_row_slice(n, n, &s.cov);
        let Some(eigen) = SymmetricEigen::try_new(c, f64::EPSILON, 10_000) else { return };
        let largest = eigen.eigenvalues.iter().copied().fold(0.0, f64::max);
        // Rounding can leave an eigenvalue of a near-singular C at or below zero; the
        // floor keeps D invertible and ConditionCov reports the trouble.
        let floor = largest * 1e-20;
        for j in 0..n {
            s.scales[j] = eigen.eigenvalues[j].max(floor).sqrt();
            for i in 0..n {
                s.basis[i * n + j] = eigen.eigenvectors[(i, j)];
            }
        }
        s.eigen_generation = s.generation;
    }
}

fn min_max(values: &[f64]) -> (f64, f64) {
    values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)))
}

/// Every rule a resumed state must meet, so that nothing after it can panic or go
/// non-finite because of an edited file.
fn check_state(s: &State, st: &Strategy) -> CmaesResult<()> {
    let n = st.n;
    let finite = |field: &str, values: &[f64], len: usize| -> CmaesResult<()> {
        if values.len() != len {
            return invalid(format!("state.{field}"), "has the wrong length for x0");
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return invalid(format!("state.{field}[{i}]"), "must be finite");
        }
        Ok(())
    };
    finite("mean", &s.mean, n)?;
    finite("cov", &s.cov, n * n)?;
    finite("basis", &s.basis, n * n)?;
    finite("scales", &s.scales, n)?;
    finite("p_sigma", &s.p_sigma, n)?;
    finite("p_c", &s.p_c, n)?;
    finite("history", &s.history, s.history.len())?;
    if !(s.sigma.is_finite() && s.sigma > 0.0) {
        return invalid("state.sigma", "must be finite and positive");
    }
    if let Some(i) = s.scales.iter().position(|&d| d <= 0.0) {
        return invalid(format!("state.scales[{i}]"), "must be positive");
    }
    for i in 0..n {
        for j in 0..i {
            if s.cov[i * n + j] != s.cov[j * n + i] {
                return invalid("state.cov", "must be symmetric");
            }
        }
    }
    if s.eigen_generation > s.generation {
        return invalid("state.eigen_generation", "must not exceed generation");
    }
    if s.history.len() > st.history_len {
        return invalid("state.history", "is longer than TolFun reads");
    }
    if s.last_spread.is_some_and(|r| !(r.is_finite() && r >= 0.0)) {
        return invalid("state.last_spread", "must be finite and non-negative");
    }
    if let Err(rule) = s.rng.check() {
        return invalid("state.rng", rule);
    }
    if let Some(pending) = &s.pending {
        if pending.len() != st.lambda {
            return invalid("state.pending", "must hold one vector per candidate");
        }
        for (k, z) in pending.iter().enumerate() {
            finite(&format!("pending[{k}]"), z, n)?;
        }
    }
    if let Some(best) = &s.best {
        finite("best.x", &best.x, n)?;
        if !best.f.is_finite() {
            return invalid("state.best.f", "must be finite");
        }
    }
    Ok(())
}
