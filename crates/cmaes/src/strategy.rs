//! The strategy parameters of (mu/mu_w, lambda)-CMA-ES, from Hansen's tutorial (2016),
//! Table 1 with positive recombination weights only. They follow from the dimension and
//! the population, so a state carries neither.

/// The constants of one run.
#[derive(Debug, Clone)]
pub(crate) struct Strategy {
    /// The dimension n.
    pub n: usize,
    /// The population lambda.
    pub lambda: usize,
    /// Recombination weights of the mu best, decreasing, summing to 1.
    pub weights: Vec<f64>,
    pub mu_eff: f64,
    pub c_sigma: f64,
    pub d_sigma: f64,
    pub c_c: f64,
    pub c_1: f64,
    pub c_mu: f64,
    /// E||N(0, I)||, approximated as in the tutorial.
    pub chi_n: f64,
    /// Generations between eigendecompositions of C: the tutorial's lambda / (c_1 + c_mu)
    /// / n / 10 evaluations, which keeps the O(n^3) decomposition at O(n^2) a sample.
    pub eigen_interval: f64,
    /// Generations of best values `TolFun` looks at: 10 + ceil(30 n / lambda).
    pub history_len: usize,
}

impl Strategy {
    pub(crate) fn new(n: usize, lambda: usize) -> Self {
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu)
            .map(|i| libm::log((lambda as f64 + 1.0) / 2.0) - libm::log(i as f64))
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();

        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let alpha_cov = 2.0;
        let c_1 = alpha_cov / ((nf + 1.3) * (nf + 1.3) + mu_eff);
        let c_mu = (1.0 - c_1).min(
            alpha_cov * (mu_eff - 2.0 + 1.0 / mu_eff)
                / ((nf + 2.0) * (nf + 2.0) + alpha_cov * mu_eff / 2.0),
        );
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        let eigen_interval = 1.0 / ((c_1 + c_mu) * nf * 10.0);
        let history_len = 10 + (30 * n).div_ceil(lambda);
        Self {
            n,
            lambda,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
            eigen_interval,
            history_len,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_population_in_ten_dimensions_matches_the_tutorial_formulas() {
        let s = Strategy::new(10, 20);
        assert_eq!(s.weights.len(), 10);
        assert!((s.weights.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        assert!(s.weights.windows(2).all(|w| w[0] > w[1]));
        // mu_eff lies between 1 and mu, about lambda / 4 for these weights.
        assert!(s.mu_eff > 5.0 && s.mu_eff < 6.0, "mu_eff {}", s.mu_eff);
        assert!(s.c_1 + s.c_mu <= 1.0);
        assert!(s.c_sigma < 1.0 && s.c_c < 1.0 && s.d_sigma >= 1.0);
        assert!((s.chi_n - 3.0847).abs() < 1e-3, "chi_n {}", s.chi_n);
        assert_eq!(s.history_len, 25);
    }
}
