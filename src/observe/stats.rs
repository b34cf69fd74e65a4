//! Means of correlated series with honest standard errors, and the mean ±
//! standard error of a set of independent values. Undefined numbers are
//! `None` (JSON null), never NaN.
//!
//! # Blocking (Flyvbjerg & Petersen 1989)
//!
//! A time series of n correlated samples has a standard error of its mean
//! larger than std/√n. Blocking averages neighbouring pairs again and again:
//! level k holds the n_k = ⌊n / 2^k⌋ means of blocks of 2^k samples. At each
//! level the naive estimate
//!
//! ```text
//! e_k² = s_k² / n_k,     s_k² = Σ (x̄_b − x̄_k)² / (n_k − 1)
//! ```
//!
//! rises with k while the blocks are still correlated and levels off once
//! they are longer than the correlation time; the plateau is the error of
//! the mean. The level is chosen by the lag-one test of Jonsson (2018, Phys.
//! Rev. E 98, 043304): with ρ_k the lag-one autocorrelation of the block
//! means at level k, under no correlation n_k ρ_k² is χ²(1), so the first
//! level j with
//!
//! ```text
//! M_j = Σ_{k ≥ j} n_k ρ_k²  <  χ²_{0.99}(number of levels from j)
//! ```
//!
//! among the levels with at least [`MIN_BLOCKS`] blocks is the plateau: its
//! e_j is the standard error, 2^j the block length, and n_eff = s_0² / e_j²
//! the effective number of independent samples.
//! When no level with enough blocks passes, the series is too short for a
//! plateau: the standard error is `None` and `note` says why (a small number
//! that looks fine would be worse).
//!
//! The accumulator ([`Stats`]) keeps, per level, the count, the sums of the
//! values, their squares and the products of neighbours, all shifted by the
//! first value (so no precision is lost to a large mean), and the half-built
//! block waiting for its pair: O(log n) memory, any length, and it goes into
//! a checkpoint as it is.

use serde::{Deserialize, Serialize};

/// Blocks a blocking level needs for its error to count (the error of an
/// error from b blocks is about 1/√(2(b − 1)), 18 % at 16).
pub const MIN_BLOCKS: u64 = 16;

/// One blocking level: block means of 2^k samples, shifted by the series'
/// first value.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
struct Level {
    n: u64,
    sum: f64,
    sum_sq: f64,
    /// Σ x_i x_{i+1} over neighbouring block means.
    sum_lag: f64,
    first: f64,
    last: f64,
    /// A block mean waiting for its pair, to form the next level.
    pending: Option<f64>,
}

impl Level {
    fn push(&mut self, x: f64) -> Option<f64> {
        if self.n == 0 {
            self.first = x;
        } else {
            self.sum_lag += self.last * x;
        }
        self.n += 1;
        self.sum += x;
        self.sum_sq += x * x;
        self.last = x;
        match self.pending.take() {
            Some(p) => Some(0.5 * (p + x)),
            None => {
                self.pending = Some(x);
                None
            }
        }
    }

    /// Sample variance of the block means.
    fn var(&self) -> Option<f64> {
        (self.n >= 2).then(|| {
            let n = self.n as f64;
            let mean = self.sum / n;
            ((self.sum_sq - n * mean * mean) / (n - 1.0)).max(0.0)
        })
    }

    /// Lag-one autocorrelation of the block means (biased estimator).
    fn rho(&self) -> Option<f64> {
        if self.n < 3 {
            return None;
        }
        let n = self.n as f64;
        let m = self.sum / n;
        let c0 = self.sum_sq / n - m * m;
        // Σ (x_i − m)(x_{i+1} − m) over the n − 1 neighbour pairs.
        let c1 =
            (self.sum_lag - m * (2.0 * self.sum - self.first - self.last) + (n - 1.0) * m * m) / n;
        (c0 > 0.0).then(|| c1 / c0)
    }
}

/// Running statistics of a series: mean, spread and the blocking levels.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    n: u64,
    /// The first value; every level is shifted by it.
    shift: f64,
    levels: Vec<Level>,
}

impl Stats {
    pub fn push(&mut self, x: f64) {
        if self.n == 0 {
            self.shift = x;
        }
        self.n += 1;
        let mut v = Some(x - self.shift);
        let mut k = 0;
        while let Some(x) = v {
            if self.levels.len() == k {
                self.levels.push(Level::default());
            }
            v = self.levels[k].push(x);
            k += 1;
        }
    }

    /// Values pushed.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// Mean, spread and the blocking standard error (module docs).
    pub fn summary(&self) -> MeanStd {
        let Some(l0) = self.levels.first() else {
            return MeanStd::empty(0);
        };
        let n = self.n as f64;
        let var0 = l0.var();
        let mut out = MeanStd {
            n: self.n,
            mean: Some(self.shift + l0.sum / n),
            std: var0.map(f64::sqrt),
            sem: None,
            block_samples: None,
            n_eff: None,
            note: None,
        };
        let Some(var0) = var0 else {
            out.note = Some("one sample: no spread".into());
            return out;
        };
        if var0 == 0.0 {
            out.sem = Some(0.0);
            out.block_samples = Some(1);
            out.n_eff = Some(n);
            return out;
        }
        // n_k ρ_k² of every level that has a ρ, once; Jonsson's statistic
        // of level j is the sum of those from j on.
        let all = self.levels.iter().take_while(|l| l.n >= 3).count();
        let terms: Vec<f64> = self.levels[..all]
            .iter()
            .map(|l| l.n as f64 * l.rho().unwrap_or(0.0).powi(2))
            .collect();
        // Levels with enough blocks (a prefix of those with a ρ).
        let usable = self.levels.iter().take_while(|l| l.n >= MIN_BLOCKS).count();
        for j in 0..usable {
            let m: f64 = terms[j..].iter().sum();
            if m < chi2_99(all - j) {
                let l = &self.levels[j];
                let e2 = l.var().unwrap_or(0.0) / l.n as f64;
                out.sem = Some(e2.sqrt());
                out.block_samples = Some(1 << j);
                out.n_eff = Some(if e2 > 0.0 { var0 / e2 } else { n });
                return out;
            }
        }
        out.note = Some(format!(
            "{} samples are too few for the blocking error to level off (the samples stay correlated up to the longest blocks with {MIN_BLOCKS} or more): no standard error; collect for longer",
            self.n
        ));
        out
    }
}

/// The 0.99 quantile of χ² with `dof` degrees of freedom (Wilson–Hilferty,
/// within 1 % from 1 dof on; exact table for the smallest).
fn chi2_99(dof: usize) -> f64 {
    const TABLE: [f64; 6] = [6.635, 9.210, 11.345, 13.277, 15.086, 16.812];
    if (1..=6).contains(&dof) {
        return TABLE[dof - 1];
    }
    let k = dof.max(1) as f64;
    let z = 2.326_348;
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

/// Mean, sample standard deviation and standard error of the mean.
///
/// For a time series (the µ(t) means, v_cm, A_r, µ_d windows) the standard
/// error is the blocking one and `block_samples`, `n_eff` say how it was
/// found; for a set of independent values ([`MeanStd::of_independent`]) it
/// is std / √n and the block is one value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    pub n: u64,
    pub mean: Option<f64>,
    pub std: Option<f64>,
    pub sem: Option<f64>,
    /// Samples per block at the blocking plateau.
    #[serde(default)]
    pub block_samples: Option<u64>,
    /// Effective number of independent samples, std² / sem².
    #[serde(default)]
    pub n_eff: Option<f64>,
    /// Why there is no standard error, when there is none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

impl Default for MeanStd {
    fn default() -> Self {
        MeanStd::empty(0)
    }
}

impl MeanStd {
    fn empty(n: u64) -> Self {
        MeanStd {
            n,
            mean: None,
            std: None,
            sem: None,
            block_samples: None,
            n_eff: None,
            note: Some("no samples".into()),
        }
    }

    /// Blocking statistics of a series (module docs).
    pub fn of(xs: &[f64]) -> Self {
        let mut s = Stats::default();
        xs.iter().for_each(|&x| s.push(x));
        s.summary()
    }

    /// Mean ± std/√n of values known to be independent (replicas, seeds).
    pub fn of_independent(xs: &[f64]) -> Self {
        let n = xs.len();
        if n == 0 {
            return MeanStd::empty(0);
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let std = (n >= 2)
            .then(|| (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt());
        MeanStd {
            n: n as u64,
            mean: Some(mean),
            std,
            sem: std.map(|s| s / (n as f64).sqrt()),
            block_samples: Some(1),
            n_eff: Some(n as f64),
            note: (n < 2).then(|| "one value: no spread".into()),
        }
    }
}
