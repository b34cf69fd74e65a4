//! The measurements of the laboratory protocols (MODEL §4 [ext]) from the
//! sampled series of a run:
//!
//! * velocity steps are measured on the friction itself, µ = −F_x^base / N,
//!   since a step accelerates the slider and the piston force then carries
//!   its inertia too. The series is averaged over blocks of B samples (B
//!   the smallest power of two whose blocks slip forwards, see
//!   [`fit_rate_state_law`]). Per step: the steady µ before and after (means
//!   over the second half in time of the constant-velocity stretch on each
//!   side), the peak just after (the extremum in the first half of the
//!   stretch after: the maximum for a step up, the minimum for a step
//!   down), the direct effect Δµ = µ_peak − µ_ss,before, the steady change
//!   µ_ss,after − µ_ss,before, and the evolution distance: the slip from the
//!   peak until µ is within 1/e of the peak's excess over µ_ss,after.
//!   Across all steps, a least-squares fit of the Dieterich–Ruina law
//!   µ = µ0 + a ln(V/v0) + b ln(v0 θ/D_c) integrated along the measured slip
//!   history, once with the ageing law dθ/dt = 1 − V θ / D_c (seed eqs.
//!   2.6–2.7) and once with the slip law dθ/dt = −(V θ / D_c) ln(V θ / D_c);
//! * a slide–hold–slide is measured on µ = F_piston / N, what a laboratory
//!   load cell reads (the reload is slow, the slider starts from rest): per
//!   hold the steady µ before it, the peak µ_s in the first half (in time)
//!   of the reload after it (a 5-sample running mean), and the healing rate
//!   dµ_s/d log10 t_h by a straight-line fit over the holds, with Student's
//!   t intervals for its few degrees of freedom ([`Healing`]).
//!
//! # Errors of the rate-and-state fit
//!
//! The residuals r_i of a fit to a continuous series are correlated, over a
//! few points (noise) or over a burst after each step (the block ringing on
//! the loading spring), and the fit's information on a, b and D_c sits in
//! the few transients after the steps. With the Jacobian J (columns ∂µ/∂µ0,
//! ∂µ/∂a, ∂µ/∂b, ∂µ/∂D_c at the fitted points, the last by a centred
//! difference), A = (JᵀJ)⁻¹, σ² = RSS / (n − 4), two estimates are made:
//!
//! ```text
//! stationary:  C_st = τ σ² A
//!              τ = max(1, 1 + 2 Σ_k ρ_k), the residuals' statistical inefficiency
//!              from a Flyvbjerg–Petersen blocking: var(mean of blocks of 2^j) /
//!              var(mean of points) at the first block 2^j = B_r with
//!              B_r³ > 2 n τ² (Lee, Needs & Drummond 2011, the plateau's start)
//! windowed:    C_w = A (Ω̂ + τ σ² D) A
//!              Ω̂ = (1/L) Σ_W (Σ_{i∈W} J_i r_i)(Σ_{i∈W} J_i r_i)ᵀ
//!              D = (1/L) Σ_W C_W A C_W,   C_W = Σ_{i∈W} J_i J_iᵀ
//!              over every window W = [j, j + L) ∩ [0, n) that holds a point,
//!              L = min(16 B_r, n / 8)
//! se(cᵀp)² = max(cᵀ C_st c, cᵀ C_w c)    (for µ0, a, b, D_c and a − b)
//! ```
//!
//! Ω̂ is the Newey–West (Bartlett) sandwich with bandwidth L, written as a sum
//! over overlapping windows: a pair of points |i − k| < L apart is in L − |i −
//! k| windows. The window is long against the correlation time (B_r is where
//! the blocking has converged) so that a burst of correlated residual is
//! summed whole, oscillations cancelling as they do in the fit. Its weakness is
//! that the fit absorbs the part of the noise that looks like its own columns,
//! most where a window holds much of a parameter's information: for
//! uncorrelated noise of variance s², E[Ω̂] = s² (JᵀJ − D). The term τ σ² D
//! restores that part for noise with the residuals' long-run variance τ σ².
//! C_st alone is right for stationary noise but blind to a burst, which it
//! averages over the whole series; C_w sees the burst. Taking the larger never
//! reports less than either, and since τ ≥ 1, never less than the errors for
//! uncorrelated residuals, σ² A (the χ² rule of MODEL §9: correlation can only
//! widen the errors). The synthetic spring–slider tests (tests/protocol.rs)
//! check that ± 1 se covers the true a, b, D_c in 55–80 % and ± 2 se in ≥ 90 %
//! of noise seeds, for AR(1) noise of 1 to 30 samples' correlation with ringing
//! after each step, under both laws.
//!
//! # Flags
//!
//! A fit is `valid` unless one of these holds; each raised flag is a sentence
//! in `flags` with the numbers: a ≤ 0 (no direct effect: not rate-and-state
//! friction); D_c shorter than two fitted points' slip (twice the median slip
//! from one block to the next: the evolution is unresolved); D_c longer than
//! the slip after the last velocity step (the state never reached its new
//! steady state); D_c at an end of the searched range; standard errors
//! undefined. A healing rate ≤ 0 is flagged as no healing measured.

use super::fit::{linear_fit, student_t_two_sided, LinearFit};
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
        /// The fit with the ageing law.
        rate_state: Option<RateStateFit>,
        /// Why there is no fit, when there is none.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate_state_note: Option<String>,
        /// The same fit with the slip law (absent where the ageing law's
        /// fit is, for the same reason; boxed to keep the enum small).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate_state_slip: Option<Box<RateStateFit>>,
    },
    SlideHoldSlide {
        holds: Vec<HoldResult>,
        /// dµ_s / d log10 t_h.
        healing: Option<Healing>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        healing_note: Option<String>,
        /// Which holds the healing fit left out, and why.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        excluded_note: Option<String>,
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

/// The state evolution law of a rate-and-state fit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StateLaw {
    /// Dieterich's ageing law, dθ/dt = 1 − V θ / D_c.
    #[default]
    Ageing,
    /// Ruina's slip law, dθ/dt = −(V θ / D_c) ln(V θ / D_c).
    Slip,
}

/// The rate-and-state fit with its standard errors (module docs,
/// "Errors" and "Flags").
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RateStateFit {
    /// The state law fitted (`"ageing"` or `"slip"`).
    #[serde(default)]
    pub law: StateLaw,
    pub mu0: f64,
    pub a: f64,
    pub b: f64,
    pub d_c: f64,
    pub a_minus_b: f64,
    /// Standard errors (None where the fit's matrix is singular): the
    /// larger of the stationary estimate, inflated by the residuals'
    /// correlation `residual_tau`, and the windowed sandwich over
    /// `error_window` fitted points, never below the errors for
    /// uncorrelated residuals.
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
    /// The residuals' lag-1 autocorrelation (informative only; the errors
    /// use `residual_tau`).
    pub residual_autocorrelation: f64,
    /// The residuals' statistical inefficiency τ = 1 + 2 Σ ρ_k (in fitted
    /// points, ≥ 1) from their Flyvbjerg–Petersen blocking.
    #[serde(default = "one")]
    pub residual_tau: f64,
    /// The window of the sandwich estimate, in fitted points.
    #[serde(default)]
    pub error_window: usize,
    /// Samples per block.
    pub block_samples: usize,
    /// D_c lies at an end of the searched range (1e-3 … 10 × the slip).
    pub d_c_at_bound: bool,
    /// No flag was raised.
    #[serde(default = "yes")]
    pub valid: bool,
    /// Why the fit is not to be trusted, each a sentence with the numbers.
    #[serde(default)]
    pub flags: Vec<String>,
    /// The critical stiffness K_c = N (b − a) / D_c [m0/t0²] (MODEL §2
    /// [ext]), where b > a; and with an attached load point its K / K_c
    /// (below 1, stick–slip is expected).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_c: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_over_k_c: Option<f64>,
    /// The fit as laboratories' programs state it (xlook, rsfmodel, PyRSF).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lab: Option<Box<LabConventions>>,
}

/// A rate-and-state fit in a friction laboratory's conventions: the law's
/// name, one state variable, D_c with its error in ln D_c (an asymmetric
/// interval), the parameters' correlation matrix, and the loading
/// stiffness as given, k = K/N in µ per unit slip (the fit integrates the
/// law along the measured slip, so K is neither fitted nor needed).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct LabConventions {
    /// "Dieterich (ageing)" or "Ruina (slip)".
    pub law: String,
    pub state_variables: u32,
    /// se(ln D_c) = se(D_c) / D_c, and D_c e^{∓se(ln D_c)}.
    pub ln_d_c_se: Option<f64>,
    pub d_c_1sigma: Option<[f64; 2]>,
    /// The correlation of (µ0, a, b, D_c), from the stationary estimate
    /// τ σ² (JᵀJ)⁻¹ (module docs, "Errors").
    pub correlation: Option<[[f64; 4]; 4]>,
    /// k = K/N [1/l0] with an attached load point, and k/k_c, k_c =
    /// (b − a)/D_c (= K/K_c).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_over_k_c: Option<f64>,
}

impl LabConventions {
    fn of(law: StateLaw, d_c: f64, d_c_se: Option<f64>, errors: Option<&Errors>) -> Self {
        let ln_se = d_c_se.map(|s| s / d_c).filter(|s| s.is_finite());
        let correlation = errors.and_then(|e| {
            // Symmetrised: the inverse is symmetric only to rounding.
            let c: Mat4 = std::array::from_fn(|p| {
                std::array::from_fn(|q| 0.5 * (e.stationary[p][q] + e.stationary[q][p]))
            });
            let d: [f64; 4] = std::array::from_fn(|p| c[p][p].sqrt());
            d.iter()
                .all(|x| x.is_finite() && *x > 0.0)
                .then(|| std::array::from_fn(|p| std::array::from_fn(|q| c[p][q] / (d[p] * d[q]))))
        });
        LabConventions {
            law: match law {
                StateLaw::Ageing => "Dieterich (ageing)",
                StateLaw::Slip => "Ruina (slip)",
            }
            .into(),
            state_variables: 1,
            ln_d_c_se: ln_se,
            d_c_1sigma: ln_se.map(|s| [d_c * (-s).exp(), d_c * s.exp()]),
            correlation,
            k: None,
            k_over_k_c: None,
        }
    }
}

impl RateStateFit {
    /// Sets K_c = N (b − a) / D_c under the normal load `n`, and K / K_c
    /// for an attached loading of stiffness `k` (none for the push-only
    /// piston, whose stiffness holds only while it touches; none where
    /// b ≤ a: steady sliding is stable at any stiffness).
    pub fn set_critical_stiffness(&mut self, k: Option<f64>, n: f64) {
        let k_c = n * (self.b - self.a) / self.d_c;
        (self.k_c, self.k_over_k_c) = if k_c > 0.0 && k_c.is_finite() {
            (Some(k_c), k.map(|k| k / k_c))
        } else {
            (None, None)
        };
        if let Some(lab) = self.lab.as_mut() {
            (lab.k, lab.k_over_k_c) = (k.map(|k| k / n), self.k_over_k_c);
        }
    }
}

impl ProtocolResults {
    /// [`RateStateFit::set_critical_stiffness`] on each fit.
    pub fn set_critical_stiffness(&mut self, k: Option<f64>, n: f64) {
        if let ProtocolResults::VelocitySteps {
            rate_state,
            rate_state_slip,
            ..
        } = self
        {
            rate_state
                .iter_mut()
                .for_each(|f| f.set_critical_stiffness(k, n));
            rate_state_slip
                .iter_mut()
                .for_each(|f| f.set_critical_stiffness(k, n));
        }
    }
}

fn yes() -> bool {
    true
}

fn one() -> f64 {
    1.0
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
    /// The slider's creep during the hold: its slip from the hold's start
    /// to its end [l0] (means of the hold's first and last 5 samples, as
    /// for µ, so that with the load point at rest the relaxation is the
    /// loading stiffness × the creep).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub creep: Option<f64>,
    /// µ at the hold's end, and its stress relaxation: µ at the start less
    /// µ at the end (means of the hold's first and last 5 samples).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu_hold_end: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relaxation: Option<f64>,
    /// The fraction of the hold's samples in which the load point still
    /// pressed the slider forwards (µ = F_piston / N > 0): 1 for a hold
    /// under load; less where the slider ran ahead of the stopped load
    /// point (its inertia, or a slip) and the spring went slack or pulled
    /// it back.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub under_load: Option<f64>,
    /// From the reload to the peak: the time, and the slider's slip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reload_to_peak: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_slip: Option<f64>,
    /// Whether the healing fit used this hold (holds shorter than D_c / v
    /// are left out, see `SlideHoldSlide::excluded_note`).
    #[serde(default = "yes")]
    pub in_fit: bool,
}

/// The healing rate: µ_s = intercept + rate · log10 t_h, by ordinary
/// least squares over the holds with a peak.
///
/// With 3 to 5 holds the line has 1 to 3 degrees of freedom, so the
/// standard error is itself uncertain and ± 1 se covers the true rate in
/// fewer than 68 % of cases (50 % for one degree of freedom, 61 % for
/// three), ± 2 se in far fewer than 95 % (70 %, 86 %), for Gaussian
/// scatter of the peaks. The intervals to quote are `rate_ci68`
/// and `rate_ci95`: rate ± t_q(n − 2) · rate_se with Student's t quantile
/// for a two-sided 68.27 % and 95 % interval (1.837 and 12.71 for one
/// degree of freedom, 1.197 and 3.182 for three).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Healing {
    pub rate_per_decade: f64,
    /// The OLS standard error of the rate, s / √Sxx with s² = RSS / (n − 2).
    pub rate_se: f64,
    /// rate ± t_{0.8413}(n − 2) · rate_se: the 1σ-equivalent interval.
    #[serde(default)]
    pub rate_ci68: [f64; 2],
    /// rate ± t_{0.975}(n − 2) · rate_se.
    #[serde(default)]
    pub rate_ci95: [f64; 2],
    pub intercept: f64,
    pub intercept_se: f64,
    pub n: usize,
    /// Degrees of freedom, n − 2.
    #[serde(default)]
    pub dof: usize,
    /// No flag was raised.
    #[serde(default = "yes")]
    pub valid: bool,
    /// Why the rate is not to be trusted, each a sentence with the numbers.
    #[serde(default)]
    pub flags: Vec<String>,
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
    let last = steps.last().map(|s| s.t);
    let fit_with = |law| {
        fit_rate_state_law(
            &tr.t[r.clone()],
            &tr.slip[r.clone()],
            &tr.mu[r.clone()],
            first.v_before,
            law,
            last,
        )
    };
    let fit = fit_with(StateLaw::Ageing);
    let rate_state_slip = fit
        .is_ok()
        .then(|| fit_with(StateLaw::Slip).ok().map(Box::new))
        .flatten();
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
        rate_state_slip,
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
        .map(|(k, _)| hold_result(holds, k, tr, &smooth, (from, end)))
        .collect();
    let (healing, healing_note) = healing_fit(&results);
    ProtocolResults::SlideHoldSlide {
        holds: results,
        healing,
        healing_note,
        excluded_note: None,
    }
}

/// The healing fit through the peaks of the holds in the fit, or why
/// there is none.
fn healing_fit(results: &[HoldResult]) -> (Option<Healing>, Option<String>) {
    let (x, y): (Vec<f64>, Vec<f64>) = results
        .iter()
        .filter(|h| h.in_fit)
        .filter_map(|h| h.mu_peak.map(|m| (h.hold.log10(), m)))
        .unzip();
    if x.len() < 3 {
        return (
            None,
            Some(format!(
                "{} hold(s) with a peak in the fit: the healing rate's fit needs 3 or more",
                x.len()
            )),
        );
    }
    match linear_fit(&x, &y, None) {
        Ok(f) => (Some(healing(&f)), None),
        Err(e) => (None, Some(e.to_string())),
    }
}

impl ProtocolResults {
    /// With an attached load point (MODEL §2.6), where the reload is the
    /// loading of the contacts: leaves the holds shorter than D_c / v out
    /// of the healing fit ([`exclude_short_holds`]) and fits again. (With
    /// the push-only piston the reload also waits for the piston to come
    /// back, so its time says nothing about D_c.)
    pub fn leave_out_short_holds(&mut self) {
        if let ProtocolResults::SlideHoldSlide {
            holds,
            healing,
            healing_note,
            excluded_note,
        } = self
        {
            *excluded_note = exclude_short_holds(holds);
            (*healing, *healing_note) = healing_fit(holds);
        }
    }
}

/// Hold k's measurements: the steady µ of the slide before it, the creep
/// and the stress relaxation during it, and the peak of the reload after.
fn hold_result(
    holds: &[Hold],
    k: usize,
    tr: &Trace,
    smooth: &[f64],
    (from, end): (f64, f64),
) -> HoldResult {
    let h = &holds[k];
    let slide_from = if k == 0 {
        from
    } else {
        holds[k - 1].t + holds[k - 1].duration
    };
    let ss = tr.mean_mu(0.5 * (slide_from + h.t), h.t);
    let hold_end = h.t + h.duration;
    let during = tr.range(h.t, hold_end);
    let ends = (!during.is_empty()).then(|| (during.start, during.end - 1));
    // The peak of the reload's first half: the slider starts to slip
    // there; later maxima belong to the sliding.
    let r_end = holds.get(k + 1).map_or(end, |n| n.t);
    let reload = tr.range(hold_end, 0.5 * (hold_end + r_end));
    let first = reload.start;
    let peak = reload.reduce(|a, b| if smooth[b] > smooth[a] { b } else { a });
    HoldResult {
        hold: h.duration,
        t: h.t,
        mu_ss_before: ss,
        mu_peak: peak.map(|i| smooth[i]),
        t_peak: peak.map(|i| tr.t[i]),
        delta_mu: peak.zip(ss).map(|(i, s)| smooth[i] - s),
        creep: ends.map(|(a, b)| {
            edge_mean(&tr.slip, b.saturating_sub(4).max(a), b)
                - edge_mean(&tr.slip, a, (a + 4).min(b))
        }),
        mu_hold_end: ends.map(|(a, b)| edge_mean(&tr.mu, b.saturating_sub(4).max(a), b)),
        relaxation: ends.map(|(a, b)| {
            edge_mean(&tr.mu, a, (a + 4).min(b)) - edge_mean(&tr.mu, b.saturating_sub(4).max(a), b)
        }),
        under_load: (!during.is_empty()).then(|| {
            let n = during.len() as f64;
            tr.mu[during.clone()].iter().filter(|&&m| m > 0.0).count() as f64 / n
        }),
        reload_to_peak: peak.map(|i| tr.t[i] - hold_end),
        peak_slip: peak.map(|i| tr.slip[i] - tr.slip[first]),
        in_fit: true,
    }
}

/// The mean of x[a..=b] (the samples at one end of a hold, none from
/// outside it).
fn edge_mean(x: &[f64], a: usize, b: usize) -> f64 {
    x[a..=b].iter().sum::<f64>() / (b + 1 - a) as f64
}

/// Leaves out of the healing fit the holds shorter than D_c / v, the time
/// the reload needs to renew the contacts: estimated, without a
/// velocity-step fit, as the median time from the reload to the peak.
/// Returns the note that says which.
fn exclude_short_holds(results: &mut [HoldResult]) -> Option<String> {
    let mut times: Vec<f64> = results.iter().filter_map(|h| h.reload_to_peak).collect();
    if times.is_empty() {
        return None;
    }
    times.sort_by(f64::total_cmp);
    let t_c = times[times.len() / 2];
    let short: Vec<String> = results
        .iter_mut()
        .filter(|h| h.hold < t_c)
        .map(|h| {
            h.in_fit = false;
            format!("{}", h.hold)
        })
        .collect();
    (!short.is_empty()).then(|| {
        format!(
            "hold(s) t_h = {} left out of the healing fit: shorter than D_c / v ≈ {t_c:.4} t0 (the median time from the reload to the peak), they do not let the contacts age past their renewal",
            short.join(", ")
        )
    })
}

/// The healing rate from the line through the peaks, with its Student's t
/// intervals and flags.
fn healing(f: &LinearFit) -> Healing {
    let interval = |coverage: f64| {
        let h = student_t_two_sided(coverage, f.dof) * f.slope_se;
        [f.slope - h, f.slope + h]
    };
    let mut flags = Vec::new();
    if f.slope.is_nan() || f.slope <= 0.0 {
        flags.push(format!(
            "the healing rate {:.4e} per decade is ≤ 0: no healing measured (the peak µ_s does not rise with the hold time)",
            f.slope
        ));
    }
    Healing {
        rate_per_decade: f.slope,
        rate_se: f.slope_se,
        rate_ci68: interval(ONE_SIGMA),
        rate_ci95: interval(0.95),
        intercept: f.intercept,
        intercept_se: f.intercept_se,
        n: f.n,
        dof: f.dof,
        valid: flags.is_empty(),
        flags,
    }
}

/// The probability of |Z| < 1 for a standard normal Z, the coverage of a
/// 1σ interval.
const ONE_SIGMA: f64 = 0.682_689_492_137_086;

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

/// The state column ψ = ln(v0 θ / D_c) at each block for D_c along the
/// block velocities `v`, from steady state at v0 (ψ = 0). Over each interval
/// V is taken constant at the mean of the interval's ends, and the law is
/// solved exactly there, so the update is stable for any step:
///
/// * ageing, dθ/dt = 1 − V θ / D_c: θ relaxes to D_c / V as
///   θ_ss + (θ − θ_ss) exp(−V Δt / D_c) (θ grows as t where V is unknown);
/// * slip, dθ/dt = −(V θ / D_c) ln(V θ / D_c): ln(V θ / D_c) decays as
///   exp(−V Δt / D_c), i.e. ψ relaxes to ψ_ss = ln(v0 / V) as
///   ψ_ss + (ψ − ψ_ss) exp(−V Δt / D_c) (θ is constant where V is unknown
///   or zero).
fn state_column(law: StateLaw, t: &[f64], v: &[f64], v0: f64, d_c: f64) -> Vec<f64> {
    let mut psi = Vec::with_capacity(t.len());
    let mut th = d_c / v0;
    let mut p = 0.0;
    psi.push(0.0);
    for i in 1..t.len() {
        let mean = 0.5 * (v[i - 1].abs() + v[i].abs());
        let vi = if mean.is_finite() { mean } else { v[i].abs() };
        let dt = t[i] - t[i - 1];
        let moving = vi > 0.0 && vi.is_finite();
        match law {
            StateLaw::Ageing => {
                th = if moving {
                    let ss = d_c / vi;
                    ss + (th - ss) * (-vi * dt / d_c).exp()
                } else {
                    th + dt
                };
                psi.push((v0 * th / d_c).ln());
            }
            StateLaw::Slip => {
                if moving {
                    let ss = (v0 / vi).ln();
                    p = ss + (p - ss) * (-vi * dt / d_c).exp();
                }
                psi.push(p);
            }
        }
    }
    psi
}

/// The law's design columns 1, ln(V/v0) and ψ = ln(v0 θ/D_c) at the blocks
/// that slip forwards (`keep`).
fn columns(law: StateLaw, b: &Blocks, keep: &[usize], v0: f64, d_c: f64) -> [Vec<f64>; 3] {
    let psi = state_column(law, &b.t, &b.v, v0, d_c);
    [
        vec![1.0; keep.len()],
        keep.iter().map(|&i| (b.v[i] / v0).ln()).collect(),
        keep.iter().map(|&i| psi[i]).collect(),
    ]
}

/// For a given D_c: the least-squares (µ0, a, b), the design columns and
/// the residual sum of squares.
struct Given {
    coef: [f64; 3],
    cols: [Vec<f64>; 3],
    rss: f64,
}

fn given_dc(
    law: StateLaw,
    b: &Blocks,
    keep: &[usize],
    mu: &[f64],
    v0: f64,
    d_c: f64,
) -> Option<Given> {
    let cols = columns(law, b, keep, v0, d_c);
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

/// The residual sum of squares of the least-squares (µ0, a, b) for a given
/// D_c, in one pass without the columns: from the sums of the normal
/// equations, with µ centred on its mean so that RSS = Σ ỹ² − coefᵀ Xᵀỹ
/// loses no digits to the mean. `x` is ln(V/v0) at the kept blocks.
fn rss_at(
    law: StateLaw,
    b: &Blocks,
    keep: &[usize],
    x: &[f64],
    y: &[f64],
    v0: f64,
    d_c: f64,
) -> f64 {
    let psi = state_column(law, &b.t, &b.v, v0, d_c);
    let ym = y.iter().sum::<f64>() / y.len() as f64;
    let mut m = [[0.0; 3]; 3];
    let mut r = [0.0; 3];
    let mut yy = 0.0;
    for (k, &i) in keep.iter().enumerate() {
        let row = [1.0, x[k], psi[i]];
        let yc = y[k] - ym;
        yy += yc * yc;
        for p in 0..3 {
            r[p] += row[p] * yc;
            for q in p..3 {
                m[p][q] += row[p] * row[q];
            }
        }
    }
    let m: [[f64; 3]; 3] = std::array::from_fn(|p| std::array::from_fn(|q| m[p.min(q)][p.max(q)]));
    match invert(&m) {
        Some(inv) => {
            let fitted: f64 = (0..3)
                .map(|p| r[p] * (0..3).map(|q| inv[p][q] * r[q]).sum::<f64>())
                .sum();
            (yy - fitted).max(0.0)
        }
        None => f64::INFINITY,
    }
}

type Mat4 = [[f64; 4]; 4];

fn mat_mul(a: &Mat4, b: &Mat4) -> Mat4 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..4).map(|k| a[i][k] * b[k][j]).sum()))
}

fn scaled(a: &Mat4, s: f64) -> Mat4 {
    a.map(|row| row.map(|x| x * s))
}

/// Flyvbjerg–Petersen blocking of a series: for blocks of 2^k points, the
/// variance of the mean estimated from the block means, as a ratio to the
/// estimate for single points (the statistical inefficiency τ = 1 + 2 Σ ρ);
/// taken at the first block B with B³ > 2 n τ_B² (Lee, Needs & Drummond,
/// Phys. Rev. E 83, 066706, 2011: where the estimate has reached its
/// plateau), or at the largest block that leaves 4 means. Returns
/// (max(1, τ), B); (1, 1) for a constant series.
fn blocking(x: &[f64]) -> (f64, usize) {
    let n = x.len();
    let var_mean = |b: usize| -> Option<f64> {
        let nb = n / b;
        if nb < 4 {
            return None;
        }
        let means: Vec<f64> = (0..nb)
            .map(|k| x[k * b..(k + 1) * b].iter().sum::<f64>() / b as f64)
            .collect();
        let m = means.iter().sum::<f64>() / nb as f64;
        Some(means.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (nb * (nb - 1)) as f64)
    };
    let Some(v0) = var_mean(1).filter(|v| *v > 0.0) else {
        return (1.0, 1);
    };
    let mut b = 1;
    let mut last = (1.0, 1);
    while let Some(v) = var_mean(b) {
        let tau = v / v0;
        last = (tau.max(1.0), b);
        if (b as f64).powi(3) > 2.0 * n as f64 * tau * tau {
            return last;
        }
        b *= 2;
    }
    last
}

/// The window of the fit's error estimate, in fitted points, as a multiple
/// of the residuals' blocking length (see [`fit_errors`]).
const WINDOW_BLOCKS: usize = 16;

/// The error estimate of a rate-and-state fit (module docs, "Errors").
struct Errors {
    /// The stationary estimate τ σ² (JᵀJ)⁻¹.
    stationary: Mat4,
    /// The windowed sandwich A (Ω̂ + τ σ² D) A.
    windowed: Mat4,
    tau: f64,
    window: usize,
}

impl Errors {
    /// The standard error of cᵀ(µ0, a, b, D_c): the larger of the two
    /// estimates (None when neither is a finite variance).
    fn se(&self, c: [f64; 4]) -> Option<f64> {
        let quad = |m: &Mat4| -> f64 {
            (0..4)
                .map(|p| (0..4).map(|q| c[p] * m[p][q] * c[q]).sum::<f64>())
                .sum()
        };
        let v = quad(&self.stationary).max(quad(&self.windowed));
        (v.is_finite() && v >= 0.0).then(|| v.sqrt())
    }
}

/// The covariance estimates of the fitted (µ0, a, b, D_c) from the
/// Jacobian columns `jac` and the residuals (module docs, "Errors"); None
/// when JᵀJ is singular.
fn fit_errors(jac: &[&[f64]; 4], resid: &[f64]) -> Option<Errors> {
    let m = resid.len();
    let jtj: Mat4 = std::array::from_fn(|p| {
        std::array::from_fn(|q| jac[p].iter().zip(jac[q].iter()).map(|(x, y)| x * y).sum())
    });
    let a = invert(&jtj)?;
    let rss: f64 = resid.iter().map(|r| r * r).sum();
    let (tau, block) = blocking(resid);
    // The long-run variance of the residuals, never below their variance.
    let s2 = rss / (m - 4) as f64 * tau;
    let l = (WINDOW_BLOCKS * block).min(m / 8).max(1);
    // Prefix sums of g_i = J_i r_i and of J_i J_iᵀ: each window's sums in
    // O(1).
    let mut pre_g = vec![[0.0; 4]; m + 1];
    let mut pre_c = vec![[[0.0; 4]; 4]; m + 1];
    for i in 0..m {
        pre_g[i + 1] = std::array::from_fn(|p| pre_g[i][p] + jac[p][i] * resid[i]);
        pre_c[i + 1] = std::array::from_fn(|p| {
            std::array::from_fn(|q| pre_c[i][p][q] + jac[p][i] * jac[q][i])
        });
    }
    let mut omega = [[0.0; 4]; 4];
    let mut lev = [[0.0; 4]; 4];
    // Every window [j, j + L) that holds a point, clipped to [0, m): each
    // pair of points |i − k| < L apart lies in L − |i − k| of them.
    for j in (1 - l as isize)..(m as isize) {
        let lo = j.max(0) as usize;
        let hi = ((j + l as isize) as usize).min(m);
        let sw: [f64; 4] = std::array::from_fn(|p| pre_g[hi][p] - pre_g[lo][p]);
        let cw: Mat4 =
            std::array::from_fn(|p| std::array::from_fn(|q| pre_c[hi][p][q] - pre_c[lo][p][q]));
        let cac = mat_mul(&mat_mul(&cw, &a), &cw);
        for p in 0..4 {
            for q in 0..4 {
                omega[p][q] += sw[p] * sw[q];
                lev[p][q] += cac[p][q];
            }
        }
    }
    let total: Mat4 =
        std::array::from_fn(|p| std::array::from_fn(|q| (omega[p][q] + s2 * lev[p][q]) / l as f64));
    Some(Errors {
        stationary: scaled(&a, s2),
        windowed: mat_mul(&mat_mul(&a, &total), &a),
        tau,
        window: l,
    })
}

/// Fits µ0, a, b and D_c of µ = µ0 + a ln(V/v0) + b ln(v0 θ/D_c), dθ/dt =
/// 1 − V θ/D_c (seed eqs. 2.6–2.7, the ageing law) to the samples µ(t_i)
/// along the slip history `slip(t_i)`, θ starting at steady state for v0:
/// [`fit_rate_state_law`] with [`StateLaw::Ageing`] and no step time.
pub fn fit_rate_state(
    t: &[f64],
    slip: &[f64],
    mu: &[f64],
    v0: f64,
) -> Result<RateStateFit, String> {
    fit_rate_state_law(t, slip, mu, v0, StateLaw::Ageing, None)
}

/// The D_c in [e^lo, e^hi] that minimises `rss` (a function of ln D_c):
/// the best of a 61-point logarithmic grid, refined by golden section;
/// and whether the grid's best lay at an end of the range.
fn search_dc(rss: impl Fn(f64) -> f64, lo: f64, hi: f64) -> (f64, bool) {
    let grid: Vec<f64> = (0..=60).map(|k| lo + (hi - lo) * k as f64 / 60.0).collect();
    let vals: Vec<f64> = grid.iter().map(|&x| rss(x)).collect();
    let k = (0..grid.len())
        .min_by(|&p, &q| vals[p].total_cmp(&vals[q]))
        .unwrap_or(0);
    let (mut lo_k, mut hi_k) = (grid[k.saturating_sub(1)], grid[(k + 1).min(grid.len() - 1)]);
    // Golden section, each step reusing one of the two inner points.
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (hi_k - g * (hi_k - lo_k), lo_k + g * (hi_k - lo_k));
    let (mut fc, mut fd) = (rss(c), rss(d));
    for _ in 0..60 {
        if fc < fd {
            (hi_k, d, fd) = (d, c, fc);
            c = hi_k - g * (hi_k - lo_k);
            fc = rss(c);
        } else {
            (lo_k, c, fc) = (c, d, fd);
            d = lo_k + g * (hi_k - lo_k);
            fd = rss(d);
        }
    }
    let d_c = (0.5 * (lo_k + hi_k)).exp();
    (d_c, k == 0 || k == grid.len() - 1)
}

/// The flags of a rate-and-state fit (a, D_c, whether D_c is at the
/// search's end): numbers that do not describe rate-and-state friction,
/// or a D_c the data cannot tell.
fn fit_flags(
    (ca, d_c, at_bound): (f64, f64, bool),
    block_slip: &[f64],
    bs: usize,
    (t, slip, total): (&[f64], &[f64], f64),
    last_step: Option<f64>,
    (lo, hi): (f64, f64),
) -> Vec<String> {
    let n = t.len();
    let mut flags = Vec::new();
    if ca.is_nan() || ca <= 0.0 {
        flags.push(format!(
            "a = {ca:.4e} ≤ 0: the direct effect has the wrong sign (µ falls when the slip rate rises), so the fit does not describe rate-and-state friction"
        ));
    }
    let mut steps: Vec<f64> = block_slip.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let step_slip = steps.get(steps.len() / 2).copied().unwrap_or(f64::NAN);
    if d_c < 2.0 * step_slip {
        flags.push(format!(
            "D_c = {d_c:.4e} is shorter than two fitted points' slip (2 × {step_slip:.4e}, the median slip from one block of {bs} sample(s) to the next): the evolution is not resolved; sample more finely"
        ));
    }
    let after = last_step.filter(|&s| s > t[0] && s < t[n - 1]);
    let (slip_after, what) = match after {
        Some(s) => {
            let i = t.partition_point(|&x| x < s).min(n - 1);
            (
                slip[n - 1] - slip[i],
                "the slip after the last velocity step",
            )
        }
        None => (total, "the slip of the whole fit range"),
    };
    if d_c > slip_after {
        flags.push(format!(
            "D_c = {d_c:.4e} is longer than {what} ({slip_after:.4e}): the state did not reach its new steady state; slide longer after the step"
        ));
    }
    if at_bound {
        flags.push(format!(
            "D_c = {d_c:.4e} is at an end of the searched range [{:.4e}, {:.4e}] (10⁻³ to 10 × the slip): the residual has no minimum inside it",
            lo.exp(),
            hi.exp()
        ));
    }
    flags
}

/// Fits µ0, a, b and D_c of µ = µ0 + a ln(V/v0) + b ln(v0 θ/D_c) with the
/// state law `law` to the samples µ(t_i) along the slip history
/// `slip(t_i)`, θ starting at steady state for v0. `last_step` is the time
/// of the last velocity step, for the flag on a D_c longer than the slip
/// after it (without it, the slip of the whole range).
///
/// The samples are averaged over blocks of B (the smallest power of two
/// that leaves ≥ 20 blocks with ≥ 90 % of them slipping forwards); a
/// block's V is its slip over its time. θ is integrated through every
/// block, exactly for V constant over each interval ([`StateLaw`]); the
/// residuals are taken at the blocks that slip forwards. For each D_c the
/// law is linear in (µ0, a, b), solved by least squares; D_c minimises the
/// residual over a logarithmic grid from 1e-3 to 10 × the total slip,
/// refined by golden section. The standard errors and the flags are those
/// of the module docs. An error says why no fit was possible.
pub fn fit_rate_state_law(
    t: &[f64],
    slip: &[f64],
    mu: &[f64],
    v0: f64,
    law: StateLaw,
    last_step: Option<f64>,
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
    let x: Vec<f64> = keep.iter().map(|&i| (b.v[i] / v0).ln()).collect();
    let rss = |ln_dc: f64| rss_at(law, &b, &keep, &x, &y, v0, ln_dc.exp());
    let (lo, hi) = ((1e-3 * total).ln(), (10.0 * total).ln());
    let (d_c, at_bound) = search_dc(rss, lo, hi);
    let best =
        given_dc(law, &b, &keep, &y, v0, d_c).ok_or("the fit's normal equations are singular")?;
    let [mu0, ca, cb] = best.coef;
    // ∂µ/∂D_c at fixed (µ0, a, b).
    let h = 1e-4;
    let (up, down) = (
        columns(law, &b, &keep, v0, d_c * (1.0 + h)),
        columns(law, &b, &keep, v0, d_c * (1.0 - h)),
    );
    let d_col: Vec<f64> = up[2]
        .iter()
        .zip(&down[2])
        .map(|(u, d)| cb * (u - d) / (2.0 * h * d_c))
        .collect();
    let m = y.len();
    if m <= 4 {
        return Err(format!(
            "{m} blocks slip forwards: the 4 parameters leave no degrees of freedom"
        ));
    }
    let resid: Vec<f64> = (0..m)
        .map(|i| y[i] - (mu0 + ca * best.cols[1][i] + cb * best.cols[2][i]))
        .collect();
    let r2: f64 = resid.iter().map(|r| r * r).sum();
    let r1: f64 = resid.iter().zip(&resid[1..]).map(|(p, q)| p * q).sum();
    let rho = if r2 > 0.0 { r1 / r2 } else { 0.0 };
    let jac = [
        &best.cols[0][..],
        &best.cols[1][..],
        &best.cols[2][..],
        &d_col[..],
    ];
    let errors = fit_errors(&jac, &resid);
    let se = |c: [f64; 4]| errors.as_ref().and_then(|e| e.se(c));

    let mut flags = fit_flags(
        (ca, d_c, at_bound),
        &b.slip,
        bs,
        (t, slip, total),
        last_step,
        (lo, hi),
    );
    let unit = |k: usize| std::array::from_fn(|p| f64::from(u8::from(p == k)));
    let (a_se, b_se, d_c_se) = (se(unit(1)), se(unit(2)), se(unit(3)));
    if a_se.is_none() || b_se.is_none() || d_c_se.is_none() {
        flags.push(
            "the standard errors are undefined (the fit's matrix is singular): a, b and D_c are not all determined by the data".into(),
        );
    }
    Ok(RateStateFit {
        law,
        mu0,
        a: ca,
        b: cb,
        d_c,
        a_minus_b: ca - cb,
        mu0_se: se(unit(0)),
        a_se,
        b_se,
        d_c_se,
        a_minus_b_se: se([0.0, 1.0, -1.0, 0.0]),
        v0,
        n: m,
        excluded: b.v.len() - m,
        from_t: t[0],
        to_t: t[n - 1],
        rms_residual: (best.rss / m as f64).sqrt(),
        residual_autocorrelation: rho,
        residual_tau: errors.as_ref().map_or(1.0, |e| e.tau),
        error_window: errors.as_ref().map_or(0, |e| e.window),
        block_samples: bs,
        d_c_at_bound: at_bound,
        valid: flags.is_empty(),
        flags,
        k_c: None,
        k_over_k_c: None,
        lab: Some(Box::new(LabConventions::of(
            law,
            d_c,
            d_c_se,
            errors.as_ref(),
        ))),
    })
}

/// The fitted law's own response to the velocity history `v` at the times
/// `t` (for the plot: the model's curve, not the fit's values at the
/// measured slip rates): θ from steady state at the fit's v0 at `t[0]`, V
/// constant at `v[i]` from `t[i - 1]` to `t[i]` when the two agree (give a
/// step as two points at one time), the law solved exactly over each
/// interval ([`StateLaw`]). With the load point's velocities this is the
/// stiff-machine limit, where the slider slips at the load point's rate.
pub fn rate_state_response(fit: &RateStateFit, t: &[f64], v: &[f64]) -> Vec<f64> {
    let psi = state_column(fit.law, t, v, fit.v0, fit.d_c);
    v.iter()
        .zip(&psi)
        .map(|(&vi, &p)| fit.mu0 + fit.a * (vi / fit.v0).ln() + fit.b * p)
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
