//! The measurements of the laboratory protocols (MODEL §4 [ext]) from the
//! sampled series of a run:
//!
//! * velocity steps are measured on the friction itself, µ = −F_x^base / N,
//!   since a step accelerates the slider and the piston force then carries
//!   its inertia too. The series is averaged over blocks of B samples (B
//!   the smallest power of two whose blocks slip forwards, see
//!   [`fit_rate_state`]). Per step: the steady µ before and after (means
//!   over the second half in time of the constant-velocity stretch on each
//!   side), the peak just after (the extremum in the first half of the
//!   stretch after: the maximum for a step up, the minimum for a step
//!   down), the direct effect Δµ = µ_peak − µ_ss,before, the steady change
//!   µ_ss,after − µ_ss,before, and the evolution distance: the slip from the
//!   peak until µ is within 1/e of the peak's excess over µ_ss,after.
//!   Across all steps, a least-squares fit of the Dieterich–Ruina law with
//!   the ageing law (seed eqs. 2.6–2.7), µ = µ0 + a ln(V/v0) + b ln(v0 θ/D_c),
//!   dθ/dt = 1 − V θ / D_c, integrated along the measured slip history;
//! * a slide–hold–slide is measured on µ = F_piston / N, what a laboratory
//!   load cell reads (the reload is slow, the slider starts from rest): per
//!   hold the steady µ before it, the peak µ_s in the first half (in time)
//!   of the reload after it (a 5-sample running mean), and the healing rate
//!   dµ_s/d log10 t_h by a straight-line fit over the holds.

use super::fit::linear_fit;
use crate::config::{Hold, Protocol, VelocityStep};
use serde::{Deserialize, Serialize};

/// The sampled series a protocol is measured on.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    pub t: Vec<f64>,
    /// Centre-of-mass position (its differences are the slip).
    pub slip: Vec<f64>,
    /// The µ measured: −F_x^base / N for velocity steps, F_piston / N for a
    /// slide–hold–slide.
    pub mu: Vec<f64>,
}

impl Trace {
    pub fn push(&mut self, t: f64, slip: f64, mu: f64) {
        self.t.push(t);
        self.slip.push(slip);
        self.mu.push(mu);
    }

    /// Means over consecutive blocks of `b` samples (the last, shorter block
    /// dropped): t, slip and µ averaged, and the block's slip velocity: the
    /// slip from the sample before the block to the sample after it over
    /// that time, centred on the block (one-sided at the ends).
    pub fn blocks(&self, b: usize) -> Blocks {
        let b = b.max(1);
        let (len, n) = (self.t.len(), self.t.len() / b);
        let mut out = Blocks::default();
        for k in 0..n {
            let r = k * b..(k + 1) * b;
            let (i0, i1) = ((k * b).saturating_sub(1), ((k + 1) * b).min(len - 1));
            let (dt, ds) = (self.t[i1] - self.t[i0], self.slip[i1] - self.slip[i0]);
            out.t.push(self.t[r.clone()].iter().sum::<f64>() / b as f64);
            out.slip
                .push(self.slip[r.clone()].iter().sum::<f64>() / b as f64);
            out.mu.push(self.mu[r].iter().sum::<f64>() / b as f64);
            out.v.push(if dt > 0.0 { ds / dt } else { f64::NAN });
        }
        out
    }

    /// Indices of the samples with t in [t0, t1).
    fn range(&self, t0: f64, t1: f64) -> std::ops::Range<usize> {
        self.t.partition_point(|&t| t < t0)..self.t.partition_point(|&t| t < t1)
    }

    fn mean_mu(&self, t0: f64, t1: f64) -> Option<f64> {
        let r = self.range(t0, t1);
        let n = r.len();
        (n > 0).then(|| self.mu[r].iter().sum::<f64>() / n as f64)
    }

    /// The running mean of 5 samples (fewer at the ends).
    fn smoothed(&self) -> Vec<f64> {
        let n = self.mu.len();
        (0..n)
            .map(|i| {
                let (a, b) = (i.saturating_sub(2), (i + 3).min(n));
                self.mu[a..b].iter().sum::<f64>() / (b - a) as f64
            })
            .collect()
    }
}

/// A trace averaged over blocks of samples ([`Trace::blocks`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Blocks {
    pub t: Vec<f64>,
    pub slip: Vec<f64>,
    pub mu: Vec<f64>,
    /// Slip velocity over the block (NaN for a first block of one sample).
    pub v: Vec<f64>,
}

impl Blocks {
    fn as_trace(&self) -> Trace {
        Trace {
            t: self.t.clone(),
            slip: self.slip.clone(),
            mu: self.mu.clone(),
        }
    }
}

/// What a protocol measured (`summary.json` `results.protocol`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ProtocolResults {
    VelocitySteps {
        steps: Vec<StepResult>,
        rate_state: Option<RateStateFit>,
        /// Why there is no fit, when there is none.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate_state_note: Option<String>,
    },
    SlideHoldSlide {
        holds: Vec<HoldResult>,
        /// dµ_s / d log10 t_h.
        healing: Option<Healing>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        healing_note: Option<String>,
    },
}

/// One velocity step's measurements (absent where the run has no samples
/// for them).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StepResult {
    pub t: f64,
    pub travel: f64,
    pub v_before: f64,
    pub v_after: f64,
    pub mu_ss_before: Option<f64>,
    pub mu_peak: Option<f64>,
    /// Slip at the peak, from the step.
    pub peak_slip: Option<f64>,
    /// Δµ = µ_peak − µ_ss,before, and Δµ / ln(v_after / v_before) (= a for
    /// a stiff loading system, seed eq. 2.11).
    pub direct_effect: Option<f64>,
    pub a_from_direct_effect: Option<f64>,
    pub mu_ss_after: Option<f64>,
    /// µ_ss,after − µ_ss,before, and its ratio to ln(v_after / v_before)
    /// (= a − b, seed eq. 2.8).
    pub steady_change: Option<f64>,
    pub a_minus_b_from_steady: Option<f64>,
    pub evolution_distance: Option<f64>,
}

/// The rate-and-state fit with its standard errors.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RateStateFit {
    pub mu0: f64,
    pub a: f64,
    pub b: f64,
    pub d_c: f64,
    pub a_minus_b: f64,
    /// Standard errors (None where the fit's matrix is singular), inflated
    /// by the residuals' lag-1 autocorrelation ρ as (1 + ρ)/(1 − ρ).
    pub mu0_se: Option<f64>,
    pub a_se: Option<f64>,
    pub b_se: Option<f64>,
    pub d_c_se: Option<f64>,
    pub a_minus_b_se: Option<f64>,
    /// The reference velocity (the piston's before the first step).
    pub v0: f64,
    /// Blocks fitted (those that slip forwards), and those left out; the
    /// samples span [from_t, to_t].
    pub n: usize,
    pub excluded: usize,
    pub from_t: f64,
    pub to_t: f64,
    pub rms_residual: f64,
    pub residual_autocorrelation: f64,
    /// Samples per block.
    pub block_samples: usize,
    /// D_c lies at an end of the searched range (1e-3 … 10 × the slip).
    pub d_c_at_bound: bool,
}

/// One hold's measurements.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct HoldResult {
    pub hold: f64,
    pub t: f64,
    pub mu_ss_before: Option<f64>,
    /// The peak static µ of the reload after the hold.
    pub mu_peak: Option<f64>,
    pub t_peak: Option<f64>,
    pub delta_mu: Option<f64>,
}

/// The healing rate: µ_s = intercept + rate · log10 t_h.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Healing {
    pub rate_per_decade: f64,
    pub rate_se: f64,
    pub intercept: f64,
    pub intercept_se: f64,
    pub n: usize,
}

/// The protocol's measurements on `trace`, measured from `from` (the start
/// of data collection) to `end` (the run's end).
pub fn analyse(p: &Protocol, trace: &Trace, from: f64, end: f64) -> ProtocolResults {
    match p {
        Protocol::VelocitySteps { steps } => velocity_steps(steps, trace, from, end),
        Protocol::SlideHoldSlide { holds, .. } => slide_hold_slide(holds, trace, from, end),
    }
}

fn velocity_steps(steps: &[VelocityStep], tr: &Trace, from: f64, end: f64) -> ProtocolResults {
    let starts: Vec<f64> = [from]
        .into_iter()
        .chain(steps.iter().map(|s| s.t))
        .collect();
    let first = steps[0];
    let fit_from = 0.5 * (starts[0] + first.t);
    let r = tr.range(fit_from, end);
    let fit = fit_rate_state(
        &tr.t[r.clone()],
        &tr.slip[r.clone()],
        &tr.mu[r.clone()],
        first.v_before,
    );
    // The steps are measured on the fit's blocks (or single samples).
    let b = fit.as_ref().map_or_else(
        |_| block_size(&tr.t[r.clone()], &tr.slip[r]).unwrap_or(1),
        |f| f.block_samples,
    );
    let bt = tr.blocks(b).as_trace();
    let results = steps
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let before = (starts[k], s.t);
            let after = (s.t, steps.get(k + 1).map_or(end, |n| n.t));
            step_result(s, &bt, before, after)
        })
        .collect();
    let (rate_state, rate_state_note) = match fit {
        Ok(f) => (Some(f), None),
        Err(e) => (None, Some(e)),
    };
    ProtocolResults::VelocitySteps {
        steps: results,
        rate_state,
        rate_state_note,
    }
}

fn step_result(s: &VelocityStep, tr: &Trace, before: (f64, f64), after: (f64, f64)) -> StepResult {
    let mu = &tr.mu;
    let mid = |(a, b): (f64, f64)| 0.5 * (a + b);
    let ss_before = tr.mean_mu(mid(before), before.1);
    let ss_after = tr.mean_mu(mid(after), after.1);
    let up = s.v > s.v_before;
    let peak = tr.range(after.0, mid(after)).reduce(|a, b| {
        let better = if up { mu[b] > mu[a] } else { mu[b] < mu[a] };
        if better {
            b
        } else {
            a
        }
    });
    let at_step = tr.range(after.0, after.1).next();
    let log_ratio = (s.v / s.v_before).ln();
    let direct = peak.zip(ss_before).map(|(i, b)| mu[i] - b);
    let steady = ss_after.zip(ss_before).map(|(a, b)| a - b);
    let evolution = peak.zip(ss_after).and_then(|(i, ss)| {
        let excess = mu[i] - ss;
        // The peak must overshoot the new steady state in the step's sense.
        if excess == 0.0 || (excess > 0.0) != up {
            return None;
        }
        (i..tr.range(after.0, after.1).end)
            .find(|&j| (mu[j] - ss).abs() <= excess.abs() / std::f64::consts::E)
            .map(|j| tr.slip[j] - tr.slip[i])
    });
    StepResult {
        t: s.t,
        travel: s.travel,
        v_before: s.v_before,
        v_after: s.v,
        mu_ss_before: ss_before,
        mu_peak: peak.map(|i| mu[i]),
        peak_slip: peak.zip(at_step).map(|(i, j)| tr.slip[i] - tr.slip[j]),
        direct_effect: direct,
        a_from_direct_effect: direct.map(|d| d / log_ratio),
        mu_ss_after: ss_after,
        steady_change: steady,
        a_minus_b_from_steady: steady.map(|d| d / log_ratio),
        evolution_distance: evolution,
    }
}

fn slide_hold_slide(holds: &[Hold], tr: &Trace, from: f64, end: f64) -> ProtocolResults {
    let smooth = tr.smoothed();
    let results: Vec<HoldResult> = holds
        .iter()
        .enumerate()
        .map(|(k, h)| {
            let slide_from = if k == 0 {
                from
            } else {
                holds[k - 1].t + holds[k - 1].duration
            };
            let ss = tr.mean_mu(0.5 * (slide_from + h.t), h.t);
            // The peak of the reload's first half: the slider starts to slip
            // there; later maxima belong to the sliding.
            let r_end = holds.get(k + 1).map_or(end, |n| n.t);
            let reload = tr.range(h.t + h.duration, 0.5 * (h.t + h.duration + r_end));
            let peak = reload.reduce(|a, b| if smooth[b] > smooth[a] { b } else { a });
            HoldResult {
                hold: h.duration,
                t: h.t,
                mu_ss_before: ss,
                mu_peak: peak.map(|i| smooth[i]),
                t_peak: peak.map(|i| tr.t[i]),
                delta_mu: peak.zip(ss).map(|(i, s)| smooth[i] - s),
            }
        })
        .collect();
    let (x, y): (Vec<f64>, Vec<f64>) = results
        .iter()
        .filter_map(|h| h.mu_peak.map(|m| (h.hold.log10(), m)))
        .unzip();
    let (healing, healing_note) = if x.len() < 3 {
        (
            None,
            Some(format!(
                "{} hold(s) with a peak: the healing rate's fit needs 3 or more",
                x.len()
            )),
        )
    } else {
        match linear_fit(&x, &y, None) {
            Ok(f) => (
                Some(Healing {
                    rate_per_decade: f.slope,
                    rate_se: f.slope_se,
                    intercept: f.intercept,
                    intercept_se: f.intercept_se,
                    n: x.len(),
                }),
                None,
            ),
            Err(e) => (None, Some(e.to_string())),
        }
    };
    ProtocolResults::SlideHoldSlide {
        holds: results,
        healing,
        healing_note,
    }
}

/// Blocks of a fit: at least this many, and at least 90 % of them slipping
/// forwards.
const MIN_BLOCKS: usize = 20;

/// The smallest power of two B such that blocks of B samples number at
/// least [`MIN_BLOCKS`] and ≥ 90 % of them slip forwards; an error says why
/// there is none.
fn block_size(t: &[f64], slip: &[f64]) -> Result<usize, String> {
    let tr = Trace {
        t: t.to_vec(),
        slip: slip.to_vec(),
        mu: vec![0.0; t.len()],
    };
    let mut b = 1;
    while t.len() / b >= MIN_BLOCKS {
        let v = tr.blocks(b).v;
        let forward = v.iter().filter(|&&x| x > 0.0).count();
        if forward as f64 >= 0.9 * v.len() as f64 {
            return Ok(b);
        }
        b *= 2;
    }
    Err(format!(
        "{} samples, and no averaging over blocks of them leaves {MIN_BLOCKS} or more with 90 % slipping forwards (the slider sticks or moves back): no slip velocity to take the logarithm of; sample more finely, slide longer, or slide faster",
        t.len()
    ))
}

/// θ at each block for D_c along the block velocities `v`, from steady
/// state at v0: over each interval the exact solution of dθ/dt = 1 − |V|
/// θ / D_c for V constant at the mean of the interval's ends (θ grows as t
/// where the velocity is unknown), stable for any step.
fn state(t: &[f64], v: &[f64], v0: f64, d_c: f64) -> Vec<f64> {
    let mut theta = Vec::with_capacity(t.len());
    let mut th = d_c / v0;
    theta.push(th);
    for i in 1..t.len() {
        let mean = 0.5 * (v[i - 1].abs() + v[i].abs());
        let vi = if mean.is_finite() { mean } else { v[i].abs() };
        let dt = t[i] - t[i - 1];
        th = if vi > 0.0 && vi.is_finite() {
            let ss = d_c / vi;
            ss + (th - ss) * (-vi * dt / d_c).exp()
        } else {
            th + dt
        };
        theta.push(th);
    }
    theta
}

/// The law's design columns 1, ln(V/v0) and ln(v0 θ/D_c) at the blocks
/// that slip forwards (`keep`).
fn columns(b: &Blocks, keep: &[usize], v0: f64, d_c: f64) -> [Vec<f64>; 3] {
    let theta = state(&b.t, &b.v, v0, d_c);
    [
        vec![1.0; keep.len()],
        keep.iter().map(|&i| (b.v[i] / v0).ln()).collect(),
        keep.iter().map(|&i| (v0 * theta[i] / d_c).ln()).collect(),
    ]
}

/// For a given D_c: the least-squares (µ0, a, b), the design columns and
/// the residual sum of squares.
struct Given {
    coef: [f64; 3],
    cols: [Vec<f64>; 3],
    rss: f64,
}

fn given_dc(b: &Blocks, keep: &[usize], mu: &[f64], v0: f64, d_c: f64) -> Option<Given> {
    let cols = columns(b, keep, v0, d_c);
    let mut m = [[0.0; 3]; 3];
    let mut r = [0.0; 3];
    for (i, y) in mu.iter().enumerate() {
        for p in 0..3 {
            r[p] += cols[p][i] * y;
            for q in 0..3 {
                m[p][q] += cols[p][i] * cols[q][i];
            }
        }
    }
    let inv = invert(&m)?;
    let coef: [f64; 3] = std::array::from_fn(|p| (0..3).map(|q| inv[p][q] * r[q]).sum());
    let rss = mu
        .iter()
        .enumerate()
        .map(|(i, y)| (y - (0..3).map(|p| coef[p] * cols[p][i]).sum::<f64>()).powi(2))
        .sum();
    Some(Given { coef, cols, rss })
}

/// Fits µ0, a, b and D_c of µ = µ0 + a ln(V/v0) + b ln(v0 θ/D_c), dθ/dt =
/// 1 − V θ/D_c (seed eqs. 2.6–2.7) to the samples µ(t_i) along the slip
/// history `slip(t_i)`, θ starting at steady state for v0.
///
/// The samples are averaged over blocks of B (the smallest power of two
/// that leaves ≥ 20 blocks with ≥ 90 % of them slipping forwards); a
/// block's V is its slip over its time. θ is integrated through every
/// block; the residuals are taken at the blocks that slip forwards. For
/// each D_c the law is linear in (µ0, a, b), solved by least squares; D_c
/// minimises the residual over a logarithmic grid from 1e-3 to 10 × the
/// total slip, refined by golden section. The standard errors come from
/// the full Jacobian (∂µ/∂D_c by a centred difference), σ² = RSS/(n − 4),
/// inflated by (1 + ρ)/(1 − ρ) for a positive lag-1 autocorrelation ρ of
/// the residuals. An error says why no fit was possible.
pub fn fit_rate_state(
    t: &[f64],
    slip: &[f64],
    mu: &[f64],
    v0: f64,
) -> Result<RateStateFit, String> {
    let n = t.len();
    if slip.len() != n || mu.len() != n {
        return Err("t, slip and µ differ in length".into());
    }
    if v0.is_nan() || v0 <= 0.0 || t.iter().chain(slip).chain(mu).any(|x| !x.is_finite()) {
        return Err("a sample or the reference velocity is not finite and positive".into());
    }
    let bs = block_size(t, slip)?;
    let b = Trace {
        t: t.to_vec(),
        slip: slip.to_vec(),
        mu: mu.to_vec(),
    }
    .blocks(bs);
    let keep: Vec<usize> = (0..b.v.len()).filter(|&i| b.v[i] > 0.0).collect();
    let y: Vec<f64> = keep.iter().map(|&i| b.mu[i]).collect();
    let total = slip[n - 1] - slip[0];
    if total.is_nan() || total <= 0.0 {
        return Err("no slip in the fit range".into());
    }
    let rss =
        |ln_dc: f64| given_dc(&b, &keep, &y, v0, ln_dc.exp()).map_or(f64::INFINITY, |g| g.rss);
    let (lo, hi) = ((1e-3 * total).ln(), (10.0 * total).ln());
    let grid: Vec<f64> = (0..=60).map(|k| lo + (hi - lo) * k as f64 / 60.0).collect();
    let vals: Vec<f64> = grid.iter().map(|&x| rss(x)).collect();
    let k = (0..grid.len())
        .min_by(|&p, &q| vals[p].total_cmp(&vals[q]))
        .unwrap_or(0);
    let (mut lo_k, mut hi_k) = (grid[k.saturating_sub(1)], grid[(k + 1).min(grid.len() - 1)]);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (c, d) = (hi_k - g * (hi_k - lo_k), lo_k + g * (hi_k - lo_k));
        if rss(c) < rss(d) {
            hi_k = d;
        } else {
            lo_k = c;
        }
    }
    let d_c = (0.5 * (lo_k + hi_k)).exp();
    let best = given_dc(&b, &keep, &y, v0, d_c).ok_or("the fit's normal equations are singular")?;
    let [mu0, ca, cb] = best.coef;
    // ∂µ/∂D_c at fixed (µ0, a, b).
    let h = 1e-4;
    let (up, down) = (
        columns(&b, &keep, v0, d_c * (1.0 + h)),
        columns(&b, &keep, v0, d_c * (1.0 - h)),
    );
    let d_col: Vec<f64> = up[2]
        .iter()
        .zip(&down[2])
        .map(|(u, d)| cb * (u - d) / (2.0 * h * d_c))
        .collect();
    let m = y.len();
    let resid: Vec<f64> = (0..m)
        .map(|i| y[i] - (mu0 + ca * best.cols[1][i] + cb * best.cols[2][i]))
        .collect();
    let r2: f64 = resid.iter().map(|r| r * r).sum();
    let r1: f64 = resid.iter().zip(&resid[1..]).map(|(p, q)| p * q).sum();
    let rho = if r2 > 0.0 { r1 / r2 } else { 0.0 };
    let c = rho.clamp(0.0, 0.99);
    let sigma2 = best.rss / (m - 4) as f64 * (1.0 + c) / (1.0 - c);
    let jac = [&best.cols[0], &best.cols[1], &best.cols[2], &d_col];
    let jtj: [[f64; 4]; 4] = std::array::from_fn(|p| {
        std::array::from_fn(|q| jac[p].iter().zip(jac[q].iter()).map(|(x, y)| x * y).sum())
    });
    let cov = invert(&jtj).map(|inv| inv.map(|row| row.map(|x| x * sigma2)));
    let se = |k: usize| cov.and_then(|c| (c[k][k] >= 0.0).then(|| c[k][k].sqrt()));
    let amb_se = cov.and_then(|c| {
        let v = c[1][1] + c[2][2] - 2.0 * c[1][2];
        (v >= 0.0).then(|| v.sqrt())
    });
    Ok(RateStateFit {
        mu0,
        a: ca,
        b: cb,
        d_c,
        a_minus_b: ca - cb,
        mu0_se: se(0),
        a_se: se(1),
        b_se: se(2),
        d_c_se: se(3),
        a_minus_b_se: amb_se,
        v0,
        n: m,
        excluded: b.v.len() - m,
        from_t: t[0],
        to_t: t[n - 1],
        rms_residual: (best.rss / m as f64).sqrt(),
        residual_autocorrelation: rho,
        block_samples: bs,
        d_c_at_bound: k == 0 || k == grid.len() - 1,
    })
}

/// The fitted law along a trace (for the plot): (slip, µ) at the fit's
/// blocks, µ NaN where a block does not slip forwards.
pub fn rate_state_curve(fit: &RateStateFit, tr: &Trace) -> Vec<(f64, f64)> {
    let r = tr.range(fit.from_t, fit.to_t + 1e-12 * fit.to_t.abs().max(1.0));
    let sub = Trace {
        t: tr.t[r.clone()].to_vec(),
        slip: tr.slip[r.clone()].to_vec(),
        mu: tr.mu[r].to_vec(),
    };
    let b = sub.blocks(fit.block_samples);
    let all: Vec<usize> = (0..b.v.len()).collect();
    let cols = columns(&b, &all, fit.v0, fit.d_c);
    (0..b.v.len())
        .map(|i| {
            let mu = if b.v[i] > 0.0 {
                fit.mu0 + fit.a * cols[1][i] + fit.b * cols[2][i]
            } else {
                f64::NAN
            };
            (b.slip[i], mu)
        })
        .collect()
}

/// The inverse of a small symmetric positive matrix by Gauss–Jordan with
/// partial pivoting; None when singular.
fn invert<const N: usize>(m: &[[f64; N]; N]) -> Option<[[f64; N]; N]> {
    let mut a = *m;
    let mut inv = [[0.0; N]; N];
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let scale = m.iter().flatten().fold(0.0f64, |s, x| s.max(x.abs()));
    for c in 0..N {
        let p = (c..N).max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))?;
        if !(a[p][c].abs() > 1e-300 && a[p][c].abs() > 1e-14 * scale) {
            return None;
        }
        a.swap(c, p);
        inv.swap(c, p);
        let d = a[c][c];
        for k in 0..N {
            a[c][k] /= d;
            inv[c][k] /= d;
        }
        for r in 0..N {
            if r != c {
                let f = a[r][c];
                for k in 0..N {
                    a[r][k] -= f * a[c][k];
                    inv[r][k] -= f * inv[c][k];
                }
            }
        }
    }
    Some(inv)
}
