//! Running mean and spread (Welford), and the mean ± standard error of a set
//! of values. Undefined numbers are `None` (JSON null), never NaN.

use serde::{Deserialize, Serialize};

/// Running statistics of a stream of values.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    n: u64,
    mean: f64,
    m2: f64,
}

impl Stats {
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    pub fn summary(&self) -> MeanStd {
        MeanStd::from_moments(self.n, self.mean, self.m2)
    }
}

/// Mean, sample standard deviation and standard error of the mean.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct MeanStd {
    pub n: u64,
    pub mean: Option<f64>,
    pub std: Option<f64>,
    pub sem: Option<f64>,
}

impl MeanStd {
    fn from_moments(n: u64, mean: f64, m2: f64) -> Self {
        let std = (n >= 2).then(|| (m2 / (n - 1) as f64).sqrt());
        MeanStd {
            n,
            mean: (n >= 1).then_some(mean),
            std,
            sem: std.map(|s| s / (n as f64).sqrt()),
        }
    }

    pub fn of(xs: &[f64]) -> Self {
        let mut s = Stats::default();
        xs.iter().for_each(|&x| s.push(x));
        s.summary()
    }
}
