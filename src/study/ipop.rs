//! IPOP-CMA-ES on the unit cube (Auger and Hansen 2005, "A restart CMA
//! evolution strategy with increasing population size"): CMA-ES (the cmaes
//! crate) restarted with twice the population each time it stops, until the
//! caller says it is done. The falsifier ([`super::verify`]) and the tuner
//! ([`super::tune`]) both search this way.
//!
//! A candidate outside the cube is judged at its projection onto the cube,
//! plus the squared distance to it as a penalty, so the search stays inside
//! without a hard wall.

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::sim::seed::run_seed;
use crate::study::StudyError;

/// How one IPOP search starts and is seeded.
#[derive(Debug, Clone)]
pub struct Ipop {
    /// Dimensions of the cube.
    pub dims: usize,
    /// Initial step size of every restart (in the cube's units).
    pub sigma: f64,
    /// The search's seed.
    pub seed: u64,
    /// Stream of [`run_seed`] the uniform means of the restarts are drawn from.
    pub mean_stream: usize,
    /// Stream of [`run_seed`] each restart's CMA-ES is seeded from.
    pub cmaes_stream: usize,
    /// The first restart's mean (a point of the cube); `None`: a uniform one.
    pub first_mean: Option<Vec<f64>>,
}

impl Ipop {
    /// Minimise `f` over the cube until `done()`: `f` is given a point of
    /// the cube and returns its value, or `None` to stop the search (an
    /// error it keeps for its caller). Populations start at
    /// `4 + floor(3 ln dims)` and double at each restart.
    pub fn minimise(&self, done: &dyn Fn() -> bool, f: &dyn Fn(&[f64]) -> Option<f64>) -> Result<(), StudyError> {
        if let Some(m) = &self.first_mean
            && m.len() != self.dims
        {
            return Err(StudyError::Search(format!(
                "CMA-ES first mean has {} coordinates for a {}-dimensional cube",
                m.len(),
                self.dims
            )));
        }
        // Set when `f` says stop: the search ends then even if `done()` does not say so.
        let stopped = std::cell::Cell::new(false);
        let finished = || stopped.get() || done();
        let mut population = 4 + (3.0 * (self.dims as f64).ln()).floor() as usize;
        let mut restart = 0usize;
        while !finished() {
            let mean: Vec<f64> = match (&self.first_mean, restart) {
                (Some(m), 0) => m.clone(),
                _ => {
                    let mut rng = Xoshiro256PlusPlus::seed_from_u64(run_seed(self.seed, self.mean_stream, restart));
                    (0..self.dims).map(|_| rng.random::<f64>()).collect()
                }
            };
            let objective = |x: &cmaes::DVector<f64>| -> f64 {
                if finished() {
                    return f64::MAX;
                }
                let inside: Vec<f64> = x.iter().map(|v| v.clamp(0.0, 1.0)).collect();
                let penalty: f64 = x.iter().zip(&inside).map(|(a, b)| (a - b) * (a - b)).sum();
                match f(&inside) {
                    Some(v) => v + penalty,
                    None => {
                        stopped.set(true);
                        f64::MAX
                    }
                }
            };
            let mut cm = cmaes::CMAESOptions::new(mean, self.sigma)
                .population_size(population)
                .seed(run_seed(self.seed, self.cmaes_stream, restart))
                .build(objective)
                .map_err(|e| StudyError::Search(format!("CMA-ES options: {e:?}")))?;
            loop {
                let ended = cm.next().is_some();
                if ended || finished() {
                    break;
                }
            }
            drop(cm);
            population = population.saturating_mul(2);
            restart += 1;
        }
        Ok(())
    }
}
