//! Box bounds by repair and penalty (Hansen, "The CMA Evolution Strategy: A Tutorial",
//! appendix on boundaries and constraints).
//!
//! Candidates are sampled in the unbounded space. Each is evaluated at its projection
//! into the box (the repaired point, which is what `ask` hands out), and ranked by that
//! value plus a penalty `gamma * |x - repair(x)|^2`; the update then uses the unrepaired
//! sample, so the sampling distribution stays exactly Gaussian and its adaptation
//! (paths, step size, covariance) sees no artefacts of the walls.
//!
//! Why this and not the alternatives:
//! - Repair alone makes the function flat outside the box, so the mean can drift out and
//!   sigma grow there with nothing to pull it back. The penalty gives the outside a slope
//!   towards the wall, so an optimum on a bound is approached from both sides and the run
//!   converges onto the wall rather than stalling near it.
//! - Rejection and resampling stall at the walls when the optimum is on one: half the
//!   samples are rejected, and the accepted half biases the step size.
//! - A mirroring (periodic reflection) transform makes the landscape periodic, with
//!   copies of the optimum outside the box that a large sigma can see, and it distorts
//!   the step-size adaptation near a wall.
//!
//! `gamma` is scaled per generation: the interquartile range of that generation's values
//! divided by `sigma^2` times the mean variance of C, so a candidate one standard
//! deviation outside costs about as much as the typical spread of the values. CMA-ES uses
//! only the ranking within a generation, so a scale that changes between generations
//! changes nothing else. With no spread (all values equal) any positive gamma ranks by
//! distance alone, which is what pulls a mean stranded outside back in.

/// The projection of `x` into the box.
pub(crate) fn repair(x: &[f64], bounds: &[(f64, f64)]) -> Vec<f64> {
    x.iter().zip(bounds).map(|(&v, &(lower, upper))| v.clamp(lower, upper)).collect()
}

/// `|x - repaired|^2`.
pub(crate) fn distance_squared(x: &[f64], repaired: &[f64]) -> f64 {
    x.iter().zip(repaired).map(|(a, b)| (a - b) * (a - b)).sum()
}

/// The penalty weight of one generation; `values` are its finite fitness values.
pub(crate) fn penalty_weight(values: &[f64], sigma: f64, mean_variance: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let spread = match sorted.len() {
        0 => 0.0,
        len => {
            let iqr = sorted[(3 * (len - 1)) / 4] - sorted[(len - 1) / 4];
            if iqr > 0.0 { iqr } else { sorted[len - 1] - sorted[0] }
        }
    };
    let spread = if spread.is_finite() && spread > 0.0 { spread } else { 1.0 };
    let gamma = spread / (sigma * sigma * mean_variance);
    if gamma.is_finite() && gamma > 0.0 { gamma } else { 1.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repair_projects_each_coordinate() {
        let bounds = [(0.0, 1.0), (-1.0, 1.0), (2.0, 2.0)];
        assert_eq!(repair(&[-0.5, 0.5, 3.0], &bounds), vec![0.0, 0.5, 2.0]);
        assert_eq!(distance_squared(&[-0.5, 0.5, 3.0], &[0.0, 0.5, 2.0]), 1.25);
    }

    #[test]
    fn penalty_weight_is_positive_even_without_spread() {
        assert_eq!(penalty_weight(&[3.0, 3.0, 3.0], 0.5, 1.0), 4.0);
        assert_eq!(penalty_weight(&[], 1.0, 1.0), 1.0);
        // Interquartile range of 0..=8 is 6 - 2.
        let values: Vec<f64> = (0..9).map(f64::from).collect();
        assert_eq!(penalty_weight(&values, 1.0, 2.0), 2.0);
    }
}
