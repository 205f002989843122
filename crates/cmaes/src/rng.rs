//! A seeded xoshiro256** generator with standard normal samples by Marsaglia's polar method:
//! integer arithmetic, IEEE operations and `libm::log` only, so the same bits everywhere.

use serde::{Deserialize, Serialize};

/// The generator's whole state, serialised with the optimiser's so a resumed run draws the
/// same numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Rng {
    s: [u64; 4],
    /// The polar method makes normals in pairs; the second waits here.
    spare: Option<f64>,
}

impl Rng {
    /// The state is four SplitMix64 outputs of the seed, as xoshiro's authors recommend.
    pub(crate) fn seeded(seed: u64) -> Self {
        let mut x = seed;
        let mut split_mix = || {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self { s: [split_mix(), split_mix(), split_mix(), split_mix()], spare: None }
    }

    /// Whether the state can generate: xoshiro's all-zero state is a fixed point.
    pub(crate) fn check(&self) -> Result<(), &'static str> {
        if self.s == [0; 4] {
            return Err("must not be all zero");
        }
        match self.spare {
            Some(z) if !z.is_finite() => Err("spare must be finite"),
            _ => Ok(()),
        }
    }

    fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in the open interval (-1, 1).
    fn uniform_signed(&mut self) -> f64 {
        const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
        let u = ((self.next_u64() >> 11) as f64 + 0.5) * SCALE;
        2.0 * u - 1.0
    }

    /// One standard normal sample.
    pub(crate) fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        loop {
            let u = self.uniform_signed();
            let v = self.uniform_signed();
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                let factor = (-2.0 * libm::log(s) / s).sqrt();
                self.spare = Some(v * factor);
                return u * factor;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_have_zero_mean_and_unit_variance() {
        let mut rng = Rng::seeded(7);
        let n = 200_000;
        let samples: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let var = samples.iter().map(|z| (z - mean) * (z - mean)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        let beyond_two = samples.iter().filter(|z| z.abs() > 2.0).count() as f64 / n as f64;
        assert!((beyond_two - 0.0455).abs() < 0.003, "P(|z| > 2) = {beyond_two}");
    }

    #[test]
    fn the_stream_is_fixed_by_the_seed() {
        // The first xoshiro256** output for SplitMix64-seeded state 0, pinned so that a
        // change to the generator (and so to every recorded run) cannot pass unnoticed.
        let mut rng = Rng::seeded(0);
        assert_eq!(rng.next_u64(), 0x99EC_5F36_CB75_F2B4);
        assert_ne!(Rng::seeded(1), Rng::seeded(2));
    }
}
