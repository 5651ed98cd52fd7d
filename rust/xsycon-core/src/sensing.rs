//! Imperfect sensing (the `[sensing]` scenario table, docs/scenarios.md "noisy_sensing"):
//! what a carrier reads of a patch's phi_de and phi_hz. The same rule serves the built-in
//! greedy controller (at each candidate, from the run's sensing stream) and the
//! environment's observation (at each sampled cell, from the env's sensor stream).

use crate::config::Config;
use crate::rng::SimRng;
use rand::RngExt;
use rand_distr::{Distribution, Normal};

/// The sensing rule of a config.
#[derive(Debug, Clone)]
pub struct Sensor {
    noise: Option<Normal<f64>>,
    dropout: f64,
    occlusion_hz: f64,
}

impl Sensor {
    /// The rule of `cfg`'s `[sensing]` table, or None (perfect sensing, SPEC 7).
    pub fn of(cfg: &Config) -> Option<Sensor> {
        let s = cfg.sensing.as_ref()?;
        Some(Sensor {
            noise: (s.noise > 0.0).then(|| Normal::new(0.0, s.noise).expect("sd >= 0 (validated)")),
            dropout: s.dropout,
            occlusion_hz: s.occlusion_hz,
        })
    }

    /// What is read of a patch holding (phi_de, phi_hz), in this order: with probability
    /// `dropout` nothing (0, 0) and no further draws; else phi_de reads 0 if phi_hz >=
    /// `occlusion_hz` > 0 (smoke hides the demand field); then Gaussian noise is added to
    /// phi_de and then phi_hz (one draw each), each clipped at 0.
    #[inline]
    pub fn sense(&self, de: f64, hz: f64, rng: &mut SimRng) -> (f64, f64) {
        if self.dropout > 0.0 && rng.random::<f64>() < self.dropout {
            return (0.0, 0.0);
        }
        let de = if self.occlusion_hz > 0.0 && hz >= self.occlusion_hz { 0.0 } else { de };
        match &self.noise {
            Some(n) => ((de + n.sample(rng)).max(0.0), (hz + n.sample(rng)).max(0.0)),
            None => (de, hz),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensor(noise: f64, dropout: f64, occlusion_hz: f64) -> Sensor {
        let cfg = Config {
            sensing: Some(crate::config::SensingConfig { noise, dropout, occlusion_hz }),
            ..Config::default()
        };
        Sensor::of(&cfg).unwrap()
    }

    #[test]
    fn dropout_occlusion_and_noise() {
        let mut rng = crate::rng::dynamics(1);
        assert_eq!(sensor(0.0, 1.0, 0.0).sense(5.0, 2.0, &mut rng), (0.0, 0.0), "dropout 1 reads nothing");
        assert_eq!(sensor(0.0, 0.0, 0.0).sense(5.0, 2.0, &mut rng), (5.0, 2.0), "no noise: exact");
        assert_eq!(sensor(0.0, 0.0, 2.0).sense(5.0, 2.0, &mut rng), (0.0, 2.0), "smoke hides phi_de");
        assert_eq!(sensor(0.0, 0.0, 2.5).sense(5.0, 2.0, &mut rng), (5.0, 2.0), "thin smoke does not");
        let s = sensor(1.0, 0.25, 0.0);
        let n = 40_000;
        let (mut zeros, mut sum) = (0, 0.0);
        for _ in 0..n {
            let (de, _) = s.sense(100.0, 100.0, &mut rng);
            if de == 0.0 {
                zeros += 1;
            } else {
                sum += de;
            }
        }
        // Binomial(40000, 0.25): sd 87, so +-450 is > 5 sd; the mean of 30000 N(100, 1): sd 0.006.
        assert!((zeros as i64 - 10_000).abs() < 450, "{zeros}");
        assert!((sum / (n - zeros) as f64 - 100.0).abs() < 0.05);
    }
}
