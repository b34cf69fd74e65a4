//! A sweep folder's results from its run folders: `runs.csv` (a row per
//! run), `sweep.json` (per point over replicas, the fits, the count of runs
//! done) and the plots; and the µ(t) plot of one run. Deterministic: the
//! same run folders give the same files, however they were produced
//! (sharded or not, on any backend).

use super::summary::Summary;
use super::sweep::{PlanFile, PlanRun};
use super::Status;
use crate::config::sweep::RESOLUTION_KEY;
use crate::error::{Error, Result};
use crate::observe::fit::{self, MeanCi};
use crate::observe::protocol::{self, Healing, ProtocolResults, RateStateFit, Trace};
use crate::output::folder::RUNS_DIR;
use crate::output::plot::{self, ErrPoint, Labels, SeedPanel, Series};
use crate::output::{csv_error, write_atomic, write_json};
use serde::Serialize;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// The plots of one finished run, from its timeseries.csv and
/// summary.json: µ(t); with adhesion the junction lifetimes; with a
/// protocol µ against slip across the velocity steps with the
/// rate-and-state fit, or µ_s against the hold time with the healing fit.
/// The times the µ_d windows span (MODEL §8: a window closes each time the
/// centre of mass has moved `d` in the collection phase), from the samples,
/// with each window's value.
fn mu_d_windows(rows: &[crate::observe::Row], d: f64, values: &[f64]) -> Vec<(f64, f64, f64)> {
    let mut c = rows.iter().filter(|r| r.collecting);
    let Some(first) = c.next() else {
        return Vec::new();
    };
    let (x0, mut start) = (first.x_cm, first.t);
    let mut out = Vec::new();
    for r in c {
        if out.len() == values.len() {
            break;
        }
        if r.x_cm - x0 >= (out.len() + 1) as f64 * d {
            out.push((start, r.t, values[out.len()]));
            start = r.t;
        }
    }
    out
}

pub fn plot_run(dir: &Path) -> Result<()> {
    let path = dir.join("timeseries.csv");
    let mut rdr = csv::Reader::from_path(&path).map_err(|e| csv_error(&path, e))?;
    let rows = rdr
        .deserialize::<crate::observe::Row>()
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| Error::output(&path, e.to_string()))?;
    let t: Vec<f64> = rows.iter().map(|r| r.t).collect();
    let col = |f: fn(&crate::observe::Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let summary = Summary::read(&dir.join("summary.json"));
    let params = summary.as_ref().and_then(|s| s.params.as_ref());
    // −F_x/F_y only where the normal force carries a tenth of the load:
    // as F_y → 0 the ratio means nothing and spikes to any size.
    let n_min = 0.1 * params.map_or(0.0, |p| p.normal_load);
    let (a, b, c) = (
        col(|r| r.mu_load),
        rows.iter()
            .map(|r| {
                if r.f_base_y >= n_min {
                    r.mu_normal
                } else {
                    f64::NAN
                }
            })
            .collect::<Vec<f64>>(),
        col(|r| r.mu_piston),
    );
    if let Some(p) = params.filter(|p| p.protocol.is_some()) {
        crate::output::lab::write_rsf_csv(dir, &rows, p)?;
    }
    let collect = params.map(|p| p.collect_from);
    let mut series = vec![("µ = −F_x/N", &a[..])];
    // The panel is left out where the normal force never reached N/10
    // (a run stopped while the slider settles).
    if b.iter().any(|v| v.is_finite()) {
        series.push(("µ = −F_x/F_y (where F_y ≥ N/10)", &b[..]));
    }
    series.push(("µ = F_piston/N", &c[..]));
    // Smoothed over one l0 of piston travel.
    let smooth = match (params, t.get(1).zip(t.first())) {
        (Some(p), Some((t1, t0))) if p.v > 0.0 && t1 > t0 => {
            ((1.0 / (p.v * (t1 - t0))).round() as usize).clamp(1, (t.len() / 4).max(1))
        }
        _ => 1,
    };
    let marks = summary.as_ref().and_then(|s| {
        let (p, r) = (s.params.as_ref()?, s.results.as_ref()?);
        Some(plot::MuDMarks {
            mean: r.mu_d.mean?,
            sem: r.mu_d.sem,
            windows: mu_d_windows(&rows, p.window, &r.mu_d_windows),
        })
    });
    plot::plot_mu_t_panels(
        &dir.join("mu_t"),
        &Labels::MU_T,
        &t,
        &series,
        collect,
        marks.as_ref(),
        smooth,
        &params.map(protocol_spans).unwrap_or_default(),
    )?;
    let Some(results) = summary.and_then(|s| s.results) else {
        return Ok(());
    };
    if let Some(j) = results.junction_stats.as_ref().filter(|j| j.broken > 0) {
        // From the first bin with a count.
        let first = j.lifetimes.iter().position(|b| b.count > 0).unwrap_or(0);
        let bins: Vec<(f64, f64, u64)> = j.lifetimes[first..]
            .iter()
            .map(|b| (b.from, b.to, b.count))
            .collect();
        plot::plot_lifetimes(&dir.join("lifetimes"), &Labels::LIFETIMES, &bins)?;
    }
    match &results.protocol {
        Some(ProtocolResults::VelocitySteps {
            rate_state, steps, ..
        }) => {
            let steps: Vec<(f64, f64, f64)> =
                steps.iter().map(|s| (s.t, s.v_before, s.v_after)).collect();
            plot_velocity_steps(
                dir,
                &rows,
                rate_state.as_ref(),
                collect.unwrap_or(0.0),
                &steps,
            )
        }
        Some(ProtocolResults::SlideHoldSlide { holds, healing, .. }) => {
            let points: Vec<ErrPoint> = holds
                .iter()
                .filter_map(|h| {
                    let y = h.mu_peak?;
                    Some(ErrPoint {
                        x: h.hold,
                        y,
                        lo: y,
                        hi: y,
                    })
                })
                .collect();
            if points.is_empty() {
                return Ok(());
            }
            let fit = healing
                .as_ref()
                .map(|h| (h.intercept, h.rate_per_decade, h.rate_se));
            plot::plot_healing(
                &dir.join("mu_s_hold"),
                &Labels::HEALING,
                &points,
                fit,
                "peak µ of the reload after the hold",
            )
        }
        None => Ok(()),
    }
}

/// A protocol's holds and velocity steps for µ(t): (from, to, label), a
/// step as from = to.
fn protocol_spans(p: &crate::config::Params) -> Vec<(f64, f64, String)> {
    use crate::config::Protocol;
    match &p.protocol {
        Some(Protocol::SlideHoldSlide { holds, .. }) => holds
            .iter()
            .map(|h| {
                (
                    h.t,
                    h.t + h.duration,
                    format!("hold {}", plot::fmt_num(h.duration)),
                )
            })
            .collect(),
        Some(Protocol::VelocitySteps { steps }) => steps
            .iter()
            .map(|s| {
                let label = format!("{} → {}", plot::fmt_num(s.v_before), plot::fmt_num(s.v));
                (s.t, s.t, label)
            })
            .collect(),
        None => Vec::new(),
    }
}

/// A slide–hold–slide over base seeds (one point): the peak µ_s after each
/// hold, mean ± se over the runs, with the healing line of the seeds'
/// mean rate and intercept (seed_fits). Nothing for other protocols.
fn plot_hold_means(stem: &Path, list: &[(&PlanRun, &Summary)], sf: &SeedFits) -> Result<()> {
    let mut peaks: BTreeMap<u64, (f64, Vec<f64>)> = BTreeMap::new();
    for (_, s) in list {
        let Some(ProtocolResults::SlideHoldSlide { holds, .. }) =
            s.results.as_ref().and_then(|r| r.protocol.as_ref())
        else {
            continue;
        };
        for h in holds {
            if let Some(m) = h.mu_peak.filter(|m| m.is_finite()) {
                peaks
                    .entry(h.hold.to_bits())
                    .or_insert((h.hold, vec![]))
                    .1
                    .push(m);
            }
        }
    }
    let points: Vec<ErrPoint> = peaks
        .values()
        .filter_map(|(hold, v)| {
            let m = fit::mean_ci(v)?;
            let e = m.sem.unwrap_or(0.0);
            Some(ErrPoint {
                x: *hold,
                y: m.mean,
                lo: m.mean - e,
                hi: m.mean + e,
            })
        })
        .collect();
    if points.is_empty() {
        return Ok(());
    }
    let mean = |k: &str| sf.mean.get(k).and_then(|m| m.as_ref());
    let fit = mean("rate_per_decade")
        .zip(mean("intercept"))
        .map(|(r, c)| (c.mean, r.mean, r.sem.unwrap_or(f64::NAN)));
    let label = format!("peak µ after the hold, mean ± se over {} seeds", list.len());
    plot::plot_healing(stem, &Labels::HEALING, &points, fit, &label)
}

/// µ = −F_x/N against slip across the velocity steps, averaged over the
/// fit's blocks, with the fitted law's own response to the load point's
/// velocities (the stiff-machine limit) drawn over the measured slip;
/// without a fit the samples from the start of data collection.
fn plot_velocity_steps(
    dir: &Path,
    rows: &[crate::observe::Row],
    fit: Option<&RateStateFit>,
    collect_from: f64,
    steps: &[(f64, f64, f64)],
) -> Result<()> {
    let trace = Trace {
        t: rows.iter().map(|r| r.t).collect(),
        slip: rows.iter().map(|r| r.x_cm).collect(),
        mu: rows.iter().map(|r| r.mu_load).collect(),
    };
    let (x0, x, measured) = match fit {
        Some(f) => {
            let from = trace.t.partition_point(|&t| t < f.from_t);
            let to = trace.t.partition_point(|&t| t <= f.to_t);
            let sub = Trace {
                t: trace.t[from..to].to_vec(),
                slip: trace.slip[from..to].to_vec(),
                mu: trace.mu[from..to].to_vec(),
            };
            let b = sub.blocks(f.block_samples);
            let x0 = b.slip.first().copied().unwrap_or(0.0);
            (x0, b.slip.iter().map(|s| s - x0).collect(), b.mu)
        }
        None => {
            let from = trace.t.partition_point(|&t| t < collect_from);
            let x0 = trace.slip.get(from).copied().unwrap_or(0.0);
            let x: Vec<f64> = trace.slip[from..].iter().map(|s| s - x0).collect();
            (x0, x, trace.mu[from..].to_vec())
        }
    };
    // The model is drawn over the slip reached so far (its running
    // maximum), so that it does not loop back where the slider rings.
    let reached: Vec<f64> = trace
        .slip
        .iter()
        .scan(f64::NEG_INFINITY, |m, &s| {
            *m = m.max(s);
            Some(*m)
        })
        .collect();
    let slip_at = |t: f64| interpolate(&trace.t, &reached, t).map(|s| s - x0);
    // Each step at the slip the slider had then.
    let marks: Vec<(f64, String)> = steps
        .iter()
        .filter_map(|&(t, v0, v1)| {
            Some((
                slip_at(t)?,
                format!("{} → {}", plot::fmt_num(v0), plot::fmt_num(v1)),
            ))
        })
        .collect();
    if x.is_empty() {
        return Ok(());
    }
    let curve = fit.map(|f| model_curve(f, steps, slip_at));
    let legend = fit.map(|f| {
        format!(
            "fitted law at the load point's rates: a = {}, b = {}, D_c = {} l0",
            plot::fmt_num(f.a),
            plot::fmt_num(f.b),
            plot::fmt_num(f.d_c)
        )
    });
    let blocks = fit.map_or("µ (samples)".to_string(), |f| {
        format!("µ (means of {} samples)", f.block_samples)
    });
    let series: Vec<(&str, &[f64])> = vec![(blocks.as_str(), &measured[..])];
    let model = curve.as_deref().zip(legend.as_deref()).map(|(c, l)| (l, c));
    plot::plot_mu_slip(
        &dir.join("mu_slip"),
        &Labels::MU_SLIP,
        &x,
        &series,
        model,
        &marks,
    )
}

/// Points of the fitted law's response ([`protocol::rate_state_response`])
/// over the fit's range: 2000 even times, and each velocity step twice (the
/// velocity before, then after, so the jump is drawn upright), as (slip,
/// µ) with the slip where `slip_at` gives one.
fn model_curve(
    f: &RateStateFit,
    steps: &[(f64, f64, f64)],
    slip_at: impl Fn(f64) -> Option<f64>,
) -> Vec<(f64, f64)> {
    const POINTS: usize = 2000;
    let v_at = |t: f64| {
        steps
            .iter()
            .take_while(|s| s.0 <= t)
            .last()
            .map_or(f.v0, |s| s.2)
    };
    // (A grid time on a step would put its velocity before the step's
    // pair: the step's own two points stand for it.)
    let mut tv: Vec<(f64, f64)> = (0..=POINTS)
        .map(|i| f.from_t + (f.to_t - f.from_t) * i as f64 / POINTS as f64)
        .filter(|t| steps.iter().all(|s| s.0 != *t))
        .map(|t| (t, v_at(t)))
        .collect();
    for &(t, before, after) in steps.iter().filter(|s| s.0 > f.from_t && s.0 < f.to_t) {
        tv.push((t, before));
        tv.push((t, after));
    }
    // Stable: a step's two points stay in the order pushed.
    tv.sort_by(|p, q| p.0.total_cmp(&q.0));
    let (t, v): (Vec<f64>, Vec<f64>) = tv.into_iter().unzip();
    let mu = protocol::rate_state_response(f, &t, &v);
    t.iter()
        .zip(mu)
        .filter_map(|(&ti, m)| Some((slip_at(ti)?, m)))
        .collect()
}

/// `y` at `t` by linear interpolation over the increasing times `ts`; None
/// outside them.
fn interpolate(ts: &[f64], y: &[f64], t: f64) -> Option<f64> {
    let i = ts.partition_point(|&u| u < t);
    match (i.checked_sub(1), ts.get(i)) {
        (_, Some(&u)) if u == t => y.get(i).copied(),
        (Some(k), Some(&u)) => {
            let w = (t - ts[k]) / (u - ts[k]);
            Some(y[k] + w * (y[i] - y[k]))
        }
        _ => None,
    }
}

/// A run's status as summary.json spells it.
fn status_name(s: Status) -> String {
    serde_json::to_value(s)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

/// The row of one run in runs.csv (numbers as `{:e}`, blank when absent).
fn csv_row(r: &PlanRun, s: &Summary) -> Vec<String> {
    let f = |v: Option<f64>| v.map(|x| format!("{x:e}")).unwrap_or_default();
    let mut rec = vec![
        r.index.to_string(),
        r.id.clone(),
        r.point.to_string(),
        r.replica.to_string(),
        r.seed.to_string(),
    ];
    rec.extend(r.values.iter().map(|&v| f(Some(v))));
    rec.push(status_name(s.status));
    rec.push(s.error.clone().unwrap_or_default());
    let res = s.results.as_ref();
    let m = |g: fn(&crate::observe::Results) -> Option<f64>| f(res.and_then(g));
    rec.extend([
        m(|r| r.mu.mean),
        m(|r| r.mu.sem),
        m(|r| r.mu.block_samples.map(|b| b as f64)),
        m(|r| r.mu_d.mean),
        m(|r| r.mu_d.std),
        m(|r| r.mu_d.sem),
        m(|r| Some(r.mu_d.n as f64)),
        m(|r| r.mu_load.mean),
        m(|r| r.mu_normal.mean),
        m(|r| r.mu_piston.mean),
        m(|r| r.mu_dissipation.mean),
        m(|r| r.epsilon),
        m(|r| r.contact_fraction.mean),
        m(|r| r.junctions.mean),
    ]);
    // A run that never started has no steps or time to report.
    let started = s.derived.is_some();
    rec.push(f(s.derived.map(|d| d.normal_load)));
    rec.push(f(started.then_some(s.steps_done as f64)));
    rec.push(f(started.then_some(s.timing.wall_time_s)));
    rec
}

/// The columns after the swept values; `wall_time_s` stays last (tests
/// compare runs.csv without it).
const CSV_COLUMNS: [&str; 19] = [
    "status",
    "error",
    "mu_mean",
    "mu_sem",
    "mu_block_samples",
    "mu_d_mean",
    "mu_d_std",
    "mu_d_sem",
    "mu_d_windows",
    "mu_load_mean",
    "mu_normal_mean",
    "mu_piston_mean",
    "mu_dissipation_mean",
    "epsilon",
    "contact_fraction_mean",
    "junctions_mean",
    "normal_load",
    "steps",
    "wall_time_s",
];

/// The standard errors of one run's own measurements, for the error bars
/// of a point with a single replica (none when a point has several).
#[derive(Debug, Clone, Copy, Default)]
struct SingleRun {
    mu: Option<f64>,
    mu_d: Option<f64>,
    mu_load: Option<f64>,
    mu_dissipation: Option<f64>,
    friction_force: Option<f64>,
    contact_fraction: Option<f64>,
}

/// Statistics of one point over its completed replicas (sweep.json): each
/// the mean over the replicas with its spread (std, and sem = std/√n over
/// the replicas), the error bar of the plots and the fits' σ.
#[derive(Debug, Clone, Serialize)]
struct PointStats {
    values: Option<Vec<f64>>,
    runs: usize,
    normal_load: Option<f64>,
    /// The headline µ (`results.mu`, the time mean of F_piston/N).
    mu: Option<MeanCi>,
    /// With one replica the error bar is the run's own blocking standard
    /// error of µ (null where the run has none: no error bar).
    mu_single_run_sem: Option<f64>,
    /// Where the error bars come from: the spread over the replicas, or
    /// with one replica the run's own standard errors.
    error_bars: &'static str,
    mu_d: Option<MeanCi>,
    /// With one replica the error bar is the run's own µ_d standard error.
    mu_d_single_run_sem: Option<f64>,
    mu_load: Option<MeanCi>,
    mu_piston: Option<MeanCi>,
    mu_dissipation: Option<MeanCi>,
    /// µ N.
    friction_force: Option<MeanCi>,
    contact_fraction: Option<MeanCi>,
    junctions: Option<MeanCi>,
    epsilon: Option<MeanCi>,
    /// With a piston protocol: each replica's fit and their mean ± se.
    #[serde(skip_serializing_if = "Option::is_none")]
    seed_fits: Option<SeedFits>,
    #[serde(skip)]
    single: SingleRun,
}

/// What [`PointStats::error_bars`] says.
const BARS_REPLICAS: &str = "sem over the replicas (std/√n)";
const BARS_SINGLE: &str =
    "one replica: the run's own standard errors (blocking; µ_d over its windows)";
const BARS_NONE: &str = "no completed run";

impl PointStats {
    fn of(values: Option<&Vec<f64>>, list: &[(&PlanRun, &Summary)]) -> Self {
        let stat = |f: &dyn Fn(&Summary) -> Option<f64>| -> Option<MeanCi> {
            let v: Vec<f64> = list.iter().filter_map(|(_, s)| f(s)).collect();
            fit::mean_ci(&v)
        };
        let res = |s: &Summary| s.results.clone();
        let load = |s: &Summary| s.derived.map(|d| d.normal_load);
        let single = match list {
            [(_, s)] => {
                let r = res(s);
                let sem = |g: fn(&crate::observe::Results) -> Option<f64>| r.as_ref().and_then(g);
                SingleRun {
                    mu: sem(|r| r.mu.sem),
                    mu_d: sem(|r| r.mu_d.sem),
                    mu_load: sem(|r| r.mu_load.sem),
                    mu_dissipation: sem(|r| r.mu_dissipation.sem),
                    friction_force: sem(|r| r.mu.sem).zip(load(s)).map(|(e, n)| e * n.abs()),
                    contact_fraction: sem(|r| r.contact_fraction.sem),
                }
            }
            _ => SingleRun::default(),
        };
        PointStats {
            values: values.cloned(),
            runs: list.len(),
            normal_load: list.first().and_then(|(_, s)| load(s)),
            mu: stat(&|s| res(s)?.mu.mean),
            mu_single_run_sem: single.mu,
            error_bars: match list.len() {
                0 => BARS_NONE,
                1 => BARS_SINGLE,
                _ => BARS_REPLICAS,
            },
            mu_d: stat(&|s| res(s)?.mu_d.mean),
            mu_d_single_run_sem: single.mu_d,
            mu_load: stat(&|s| res(s)?.mu_load.mean),
            mu_piston: stat(&|s| res(s)?.mu_piston.mean),
            mu_dissipation: stat(&|s| res(s)?.mu_dissipation.mean),
            friction_force: stat(&|s| Some(res(s)?.mu.mean? * load(s)?)),
            contact_fraction: stat(&|s| res(s)?.contact_fraction.mean),
            junctions: stat(&|s| res(s)?.junctions.mean),
            epsilon: stat(&|s| res(s)?.epsilon),
            seed_fits: SeedFits::of(list),
            single,
        }
    }

    /// The error bar's half-width of a statistic: its sem over the
    /// replicas, with one replica the run's own standard error `single`;
    /// None when there is neither.
    fn err(&self, (m, single): (Option<&MeanCi>, Option<f64>)) -> Option<f64> {
        match self.runs {
            1 => single,
            _ => m.and_then(|m| m.sem),
        }
        .filter(|e| e.is_finite())
    }

    /// A plotted point of a statistic at x: mean ± one standard error
    /// (issue 12: a 95 % interval of two replicas, t = 12.7, dwarfs the
    /// trend; sweep.json keeps the intervals); no bar where there is no
    /// error.
    fn point(&self, x: f64, s: (Option<&MeanCi>, Option<f64>)) -> Option<ErrPoint> {
        let y = s.0?.mean;
        let e = self.err(s).unwrap_or(0.0);
        Some(ErrPoint {
            x,
            y,
            lo: y - e,
            hi: y + e,
        })
    }
}

/// One statistic of a point, with the single-run standard error that is
/// its error bar when the point has one replica.
type Stat = fn(&PointStats) -> (Option<&MeanCi>, Option<f64>);

const MU: Stat = |a| (a.mu.as_ref(), a.single.mu);
const MU_D: Stat = |a| (a.mu_d.as_ref(), a.single.mu_d);
const MU_LOAD: Stat = |a| (a.mu_load.as_ref(), a.single.mu_load);
const MU_DISSIPATION: Stat = |a| (a.mu_dissipation.as_ref(), a.single.mu_dissipation);
const FRICTION_FORCE: Stat = |a| (a.friction_force.as_ref(), a.single.friction_force);
const CONTACT_FRACTION: Stat = |a| (a.contact_fraction.as_ref(), a.single.contact_fraction);

/// The fit and plot of a one-parameter sweep over `key`, from the points
/// with a headline µ, weighted by the points' errors (when every point has
/// one).
fn fits(out: &Path, key: &str, points: &[PointStats]) -> Value {
    let pts: Vec<(f64, &PointStats)> = points
        .iter()
        .filter_map(|a| Some((*a.values.as_ref()?.first()?, a)))
        .filter(|(_, a)| a.mu.is_some())
        .collect();
    let sig = |g: Stat| -> Option<Vec<f64>> {
        let s: Vec<f64> = pts
            .iter()
            .map(|(_, a)| a.err(g(a)).unwrap_or(0.0))
            .collect();
        s.iter().all(|v| *v > 0.0).then_some(s)
    };
    let x: Vec<f64> = pts.iter().map(|p| p.0).collect();
    let mu: Vec<f64> = pts.iter().filter_map(|(_, a)| Some(a.mu?.mean)).collect();
    let at_x =
        |g: Stat| -> Vec<ErrPoint> { pts.iter().filter_map(|(x, a)| a.point(*x, g(a))).collect() };
    match key {
        "piston.v" => {
            let rf = fit::rate_fit(&x, &mu, sig(MU).as_deref(), None);
            let (load, diss, mu_d) = (at_x(MU_LOAD), at_x(MU_DISSIPATION), at_x(MU_D));
            let _ = plot::plot_mu_v_measures(
                &out.join("mu_v"),
                &Labels::MU_V,
                Series {
                    label: "µ = F_piston/N (headline): mean ± se",
                    points: &at_x(MU),
                },
                rf.as_ref().ok(),
                &[
                    Series {
                        label: "µ_load = −F_x^base/N",
                        points: &load,
                    },
                    Series {
                        label: "µ_dissipation = dissipation rate/(N v)",
                        points: &diss,
                    },
                    Series {
                        label: "µ_d (work per distance, windows)",
                        points: &mu_d,
                    },
                ],
            );
            json!({"rate_state": rf.as_ref().ok(), "rate_state_error": rf.as_ref().err().map(|e| e.to_string())})
        }
        "load.g" | "load.n" | "load.top_force" => {
            let nl: Vec<f64> = pts.iter().filter_map(|(_, a)| a.normal_load).collect();
            let mean = |g: Stat| -> Vec<f64> {
                pts.iter().filter_map(|(_, a)| Some(g(a).0?.mean)).collect()
            };
            let (fv, av) = (mean(FRICTION_FORCE), mean(CONTACT_FRACTION));
            let af = fit::amontons_fit(
                &nl,
                &fv,
                sig(FRICTION_FORCE).as_deref(),
                Some((&av, sig(CONTACT_FRACTION).as_deref())),
            );
            let at = |g: Stat| -> Vec<ErrPoint> {
                pts.iter()
                    .filter_map(|(_, a)| a.point(a.normal_load?, g(a)))
                    .collect()
            };
            let _ = plot::plot_load(
                &out.join("load"),
                &Labels::LOAD,
                plot::AREA_LABEL,
                &at(FRICTION_FORCE),
                &at(CONTACT_FRACTION),
                af.as_ref().ok(),
            );
            json!({"amontons": af.as_ref().ok(), "amontons_error": af.as_ref().err().map(|e| e.to_string())})
        }
        RESOLUTION_KEY => {
            let cv = fit::convergence(&x, &mu);
            let _ = plot::plot_mu_l0(
                &out.join("mu_l0"),
                &Labels::MU_L0,
                &at_x(MU),
                cv.as_ref().ok(),
            );
            json!({"convergence": cv.as_ref().ok(), "convergence_error": cv.as_ref().err().map(|e| e.to_string())})
        }
        _ => json!({}),
    }
}

/// Whether a run's rate-and-state fit counts in the mean over seeds: the
/// fit's own verdict (`valid`: no flag) and every standard error given.
/// (The one place that decides; [`fit_flags`] says why not.)
fn fit_valid(f: &RateStateFit) -> bool {
    f.valid
        && [f.a_se, f.b_se, f.d_c_se, f.a_minus_b_se]
            .iter()
            .all(Option::is_some)
}

/// Why [`fit_valid`] refuses a fit: the fit's flags, and a missing error.
fn fit_flags(f: &RateStateFit) -> Vec<String> {
    let mut why = f.flags.clone();
    if [f.a_se, f.b_se, f.d_c_se, f.a_minus_b_se]
        .iter()
        .any(Option::is_none)
    {
        why.push("a standard error is missing (the fit's matrix is singular)".into());
    }
    why
}

/// Whether a run's healing fit counts in the mean over seeds: its own
/// verdict (`valid`). (The one place that decides; [`healing_flags`] says
/// why not.)
fn healing_valid(h: &Healing) -> bool {
    h.valid
}

/// Why [`healing_valid`] refuses a healing fit.
fn healing_flags(h: &Healing) -> Vec<String> {
    h.flags.clone()
}

/// The parameters of the velocity-step fit, as sweep.json names them.
const RATE_STATE_PARAMS: [&str; 4] = ["a", "b", "d_c", "a_minus_b"];
/// The parameters of the healing fit.
const HEALING_PARAMS: [&str; 2] = ["rate_per_decade", "intercept"];

/// One replica's protocol fit.
#[derive(Debug, Clone, Serialize)]
struct SeedFit {
    run: String,
    seed: u64,
    /// Whether the fit counts in the mean ([`fit_valid`], [`healing_valid`]).
    valid: bool,
    /// Why not, when it does not count.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    notes: Vec<String>,
    /// Each parameter and its standard error (`a`, `a_se`, …); null where
    /// the run has no fit.
    #[serde(flatten)]
    values: BTreeMap<String, Option<f64>>,
}

/// A protocol's fits over the replicas of a point (sweep.json
/// `points[i].seed_fits`, and `seed_fits.png|svg` for a sweep of one
/// point).
#[derive(Debug, Clone, Serialize)]
struct SeedFits {
    /// "velocity-steps" (the rate-and-state fit) or "slide-hold-slide"
    /// (the healing rate).
    protocol: &'static str,
    /// Completed runs with the protocol's results, those whose fit is
    /// valid and the others.
    runs: usize,
    valid: usize,
    not_valid: usize,
    /// Why, for each run whose fit does not count: "run_0003 (seed 4): …".
    notes: Vec<String>,
    /// Mean ± se over the seeds with a valid fit, of each parameter: n,
    /// mean, std, sem = std/√n over the seeds, 95 % interval.
    mean: BTreeMap<&'static str, Option<MeanCi>>,
    seeds: Vec<SeedFit>,
}

impl SeedFits {
    /// The fits of the runs of `list` that ran a protocol; None when none
    /// did.
    fn of(list: &[(&PlanRun, &Summary)]) -> Option<Self> {
        let mut kind = None;
        let mut seeds = vec![];
        for (r, s) in list {
            let Some(p) = s.results.as_ref().and_then(|r| r.protocol.as_ref()) else {
                continue;
            };
            // Every parameter and its se, null where there is no fit.
            let mut values = BTreeMap::new();
            let params: &[&str] = match p {
                ProtocolResults::VelocitySteps { .. } => &RATE_STATE_PARAMS,
                ProtocolResults::SlideHoldSlide { .. } => &HEALING_PARAMS,
            };
            for k in params {
                values.insert(k.to_string(), None);
                values.insert(format!("{k}_se"), None);
            }
            let (this, valid, notes) = match p {
                ProtocolResults::VelocitySteps {
                    rate_state,
                    rate_state_note,
                    ..
                } => {
                    if let Some(f) = rate_state {
                        for (k, v, se) in [
                            ("a", f.a, f.a_se),
                            ("b", f.b, f.b_se),
                            ("d_c", f.d_c, f.d_c_se),
                            ("a_minus_b", f.a_minus_b, f.a_minus_b_se),
                        ] {
                            values.insert(k.to_string(), Some(v).filter(|v| v.is_finite()));
                            values.insert(format!("{k}_se"), se);
                        }
                    }
                    let (valid, notes) = match rate_state {
                        Some(f) => (fit_valid(f), fit_flags(f)),
                        None => (false, vec![no_fit(rate_state_note.as_deref())]),
                    };
                    ("velocity-steps", valid, notes)
                }
                ProtocolResults::SlideHoldSlide {
                    healing,
                    healing_note,
                    ..
                } => {
                    if let Some(h) = healing {
                        for (k, v, se) in [
                            ("rate_per_decade", h.rate_per_decade, h.rate_se),
                            ("intercept", h.intercept, h.intercept_se),
                        ] {
                            values.insert(k.to_string(), Some(v).filter(|v| v.is_finite()));
                            values.insert(format!("{k}_se"), Some(se).filter(|v| v.is_finite()));
                        }
                    }
                    let (valid, notes) = match healing {
                        Some(h) => (healing_valid(h), healing_flags(h)),
                        None => (false, vec![no_fit(healing_note.as_deref())]),
                    };
                    ("slide-hold-slide", valid, notes)
                }
            };
            if kind.is_some_and(|k| k != this) {
                continue;
            }
            kind = Some(this);
            let notes = match (valid, notes.is_empty()) {
                (true, _) => vec![],
                (false, true) => vec!["the fit is not valid".into()],
                (false, false) => notes,
            };
            seeds.push(SeedFit {
                run: r.id.clone(),
                seed: r.seed,
                valid,
                notes,
                values,
            });
        }
        let protocol = kind?;
        let params: &[&'static str] = match protocol {
            "velocity-steps" => &RATE_STATE_PARAMS,
            _ => &HEALING_PARAMS,
        };
        let mean = params
            .iter()
            .map(|&k| {
                let v: Vec<f64> = seeds
                    .iter()
                    .filter(|s| s.valid)
                    .filter_map(|s| s.values.get(k).copied().flatten())
                    .collect();
                (k, fit::mean_ci(&v))
            })
            .collect();
        let valid = seeds.iter().filter(|s| s.valid).count();
        Some(SeedFits {
            protocol,
            runs: seeds.len(),
            valid,
            not_valid: seeds.len() - valid,
            notes: seeds
                .iter()
                .filter(|s| !s.valid)
                .map(|s| format!("{} (seed {}): {}", s.run, s.seed, s.notes.join("; ")))
                .collect(),
            mean,
            seeds,
        })
    }

    /// The plot of the fits against the seed (`stem.png|svg`).
    fn plot(&self, stem: &Path) -> Result<()> {
        let (labels, params): (&Labels, &[(&str, &str)]) = match self.protocol {
            "velocity-steps" => (
                &Labels::SEED_RATE_STATE,
                &[
                    ("a", "a [-]"),
                    ("b", "b [-]"),
                    ("d_c", "D_c [l0]"),
                    ("a_minus_b", "a − b [-]"),
                ],
            ),
            _ => (
                &Labels::SEED_HEALING,
                &[("rate_per_decade", Labels::SEED_HEALING.y)],
            ),
        };
        let panels: Vec<SeedPanel> = params
            .iter()
            .map(|&(k, y_label)| {
                let point = |s: &SeedFit| -> Option<ErrPoint> {
                    let y = s.values.get(k).copied().flatten()?;
                    let e = s
                        .values
                        .get(&format!("{k}_se"))
                        .copied()
                        .flatten()
                        .filter(|e| e.is_finite())
                        .unwrap_or(0.0);
                    Some(ErrPoint {
                        x: s.seed as f64,
                        y,
                        lo: y - e,
                        hi: y + e,
                    })
                };
                let pick = |valid: bool| -> Vec<ErrPoint> {
                    self.seeds
                        .iter()
                        .filter(|s| s.valid == valid)
                        .filter_map(point)
                        .collect()
                };
                SeedPanel {
                    y_label,
                    valid: pick(true),
                    rejected: pick(false),
                    mean: self.mean.get(k).copied().flatten().map(|m| (m.mean, m.sem)),
                }
            })
            .filter(|p| !(p.valid.is_empty() && p.rejected.is_empty()))
            .collect();
        if panels.is_empty() {
            return Ok(());
        }
        plot::plot_seed_fits(stem, labels, &panels)
    }
}

/// The note of a run whose protocol gave no fit.
fn no_fit(note: Option<&str>) -> String {
    match note {
        Some(n) => format!("no fit: {n}"),
        None => "no fit".into(),
    }
}

/// sweep.json.
#[derive(Serialize)]
struct SweepFile<'a> {
    keys: &'a [String],
    replicas: u32,
    runs_planned: usize,
    runs_completed: usize,
    runs_failed: usize,
    runs_missing: usize,
    complete: bool,
    points: Vec<PointStats>,
    fits: Value,
}

/// The summaries of the plan's runs found under `out`, checked against the
/// plan's fingerprints.
fn summaries(out: &Path, plan: &PlanFile) -> Result<Vec<Option<Summary>>> {
    plan.runs
        .iter()
        .map(|r| {
            let dir = out.join(RUNS_DIR).join(&r.id);
            let Some(s) = Summary::read(&dir.join("summary.json")) else {
                return Ok(None);
            };
            if s.config_hash != r.config_hash {
                return Err(Error::output(
                    &dir,
                    format!(
                        "ran config {:?} but sweep_plan.json gives this run config {:?}: a sweep aggregates only runs of its own configs; rerun the sweep with --overwrite, or remove the folder",
                        s.config_hash, r.config_hash
                    ),
                ));
            }
            Ok(Some(s))
        })
        .collect()
}

/// Writes runs.csv, sweep.json and the sweep plots from the run folders
/// under `out` and its sweep_plan.json.
pub fn aggregate(out: &Path) -> Result<()> {
    let plan = PlanFile::read(out)?;
    let found = summaries(out, &plan)?;
    let csv_path = out.join("runs.csv");
    let mut w = csv::Writer::from_writer(vec![]);
    let header = ["index", "id", "point", "replica", "seed"]
        .iter()
        .map(|s| s.to_string())
        .chain(plan.keys.iter().cloned())
        .chain(CSV_COLUMNS.iter().map(|s| s.to_string()));
    w.write_record(header)
        .map_err(|e| csv_error(&csv_path, e))?;
    let mut per_point: Vec<Vec<(&PlanRun, &Summary)>> = vec![vec![]; plan.points.len()];
    let (mut completed, mut failed) = (0, 0);
    for (r, s) in plan.runs.iter().zip(&found) {
        let Some(s) = s else { continue };
        w.write_record(csv_row(r, s))
            .map_err(|e| csv_error(&csv_path, e))?;
        match s.status {
            Status::Completed => {
                completed += 1;
                if let Some(v) = per_point.get_mut(r.point) {
                    v.push((r, s));
                }
            }
            Status::Failed => failed += 1,
            _ => {}
        }
    }
    let bytes = w
        .into_inner()
        .map_err(|e| Error::output(&csv_path, e.to_string()))?;
    write_atomic(&csv_path, &bytes)?;
    let points: Vec<PointStats> = per_point
        .iter()
        .enumerate()
        .map(|(pi, list)| PointStats::of(plan.points.get(pi), list))
        .collect();
    // A sweep of one point (an ensemble of base seeds) has nothing to fit
    // across points; its replicas' protocol fits are plotted instead.
    let fits = match &plan.keys[..] {
        [key] if points.len() > 1 => fits(out, key, &points),
        _ => json!({}),
    };
    if let [p] = &points[..] {
        if let Some(sf) = &p.seed_fits {
            let _ = sf.plot(&out.join("seed_fits"));
            let _ = plot_hold_means(&out.join("mu_s_hold"), &per_point[0], sf);
        }
    }
    let missing = plan.runs.len() - completed - failed;
    let file = SweepFile {
        keys: &plan.keys,
        replicas: plan.replicas,
        runs_planned: plan.runs.len(),
        runs_completed: completed,
        runs_failed: failed,
        runs_missing: missing,
        complete: missing == 0,
        points,
        fits,
    };
    let path = out.join("sweep.json");
    let v = serde_json::to_value(&file).map_err(|e| Error::output(&path, e.to_string()))?;
    write_json(&path, &v)
}
