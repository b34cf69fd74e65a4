//! Plots of runs and studies (MODEL §8–9), drawn with `plotters`.
//!
//! Every plot is written twice, as `<stem>.png` (1000 × 700 pixels, or
//! 1600 × 650 for the two-panel load plot) and `<stem>.svg`; the extensions are
//! appended to `stem`, so a stem such as `out/mu_v_0.1` keeps its dot. Text uses
//! the DejaVu Sans font embedded from `assets/DejaVuSans.ttf` (plotters is built
//! without system fonts), registered once as `sans-serif`.
//!
//! Axis titles and the plot title come from a [`Labels`] so that the caller can
//! give the units the run was reported in; the `Labels::MU_T`, … constants
//! carry the non-dimensional units of MODEL §3 (l0, the unit of length
//! itself, in metres).
//!
//! Error bars are drawn from [`ErrPoint::lo`] to [`ErrPoint::hi`]: the sweeps
//! give mean ± one standard error, and the legends say so.
//!
//! Degenerate input: no data is an [`Error::Output`] naming the stem; a single
//! point, or values that are all equal, still draw, with the axis range padded
//! around them. Log axes span at least a decade, and their ticks (1, 2, 5 ×
//! 10^k or finer, by the number of decades) are drawn here rather than by
//! plotters, which labels nothing below the first power of ten in the range.

use crate::error::{Error, Result};
use crate::observe::fit::{AmontonsFit, Convergence, LinearFit, RateFit};
use plotters::coord::combinators::LogCoord;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const FONT_BYTES: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/DejaVuSans.ttf"
));
const FAMILY: &str = "sans-serif";
const SIZE: (u32, u32) = (1000, 700);
const SIZE_TWO_PANELS: (u32, u32) = (1600, 650);
/// The largest figure a run draws, for the memory estimate.
pub const LARGEST_FIGURE: (u32, u32) = SIZE_TWO_PANELS;
/// Above this many samples a µ(t) series is reduced to the minimum and
/// maximum of each of `MAX_SAMPLES / 2` time buckets: the drawn envelope is
/// unchanged at the plot's resolution and the SVG stays small.
const MAX_SAMPLES: usize = 4000;

/// The tab10 colours: distinct, and readable on white.
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];
const FIT_COLOR: RGBColor = RGBColor(214, 39, 40);
const GREY: RGBColor = RGBColor(90, 90, 90);
const LIGHT_GRID: RGBColor = RGBColor(235, 235, 235);
const BOLD_GRID: RGBColor = RGBColor(205, 205, 205);

/// Consecutive (x, y) points joined by a line.
type Polyline = Vec<(f64, f64)>;

/// A measured point with the ends of its error bar (absolute values of y;
/// the sweeps give mean ± one standard error).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrPoint {
    pub x: f64,
    pub y: f64,
    pub lo: f64,
    pub hi: f64,
}

/// The title and axis titles of a plot; axis titles should carry the unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Labels<'a> {
    pub title: &'a str,
    pub x: &'a str,
    pub y: &'a str,
}

impl<'a> Labels<'a> {
    pub const fn new(title: &'a str, x: &'a str, y: &'a str) -> Self {
        Labels { title, x, y }
    }
}

impl Labels<'static> {
    /// µ(t) of one run, non-dimensional units (MODEL §3).
    pub const MU_T: Labels<'static> = Labels::new("Friction coefficient µ(t)", "t [t0]", "µ [-]");
    /// µ against piston velocity.
    pub const MU_V: Labels<'static> =
        Labels::new("Friction against velocity", "v [l0/t0]", "µ [-]");
    /// Friction force against normal load (the area panel's y title is
    /// [`AREA_LABEL`]).
    pub const LOAD: Labels<'static> =
        Labels::new("Friction against load", "N [m0 l0/t0²]", "F [m0 l0/t0²]");
    /// µ against resolution.
    pub const MU_L0: Labels<'static> =
        Labels::new("Friction against resolution", "l0 [m]", "µ [-]");
    /// µ across velocity steps against the slider's slip.
    pub const MU_SLIP: Labels<'static> = Labels::new(
        "Velocity steps: friction against slip",
        "slip of the centre of mass [l0]",
        "µ = −F_x/N [-]",
    );
    /// Peak static µ against hold time.
    pub const HEALING: Labels<'static> = Labels::new(
        "Slide–hold–slide: healing",
        "hold time t_h [t0]",
        "µ_s = peak F_piston/N [-]",
    );
    /// Rate-and-state fits of a sweep over base seeds (the y titles are
    /// the panels').
    pub const SEED_RATE_STATE: Labels<'static> = Labels::new(
        "Velocity steps: rate-and-state fit of each base seed",
        "base seed",
        "",
    );
    /// Healing rates of a sweep over base seeds.
    pub const SEED_HEALING: Labels<'static> = Labels::new(
        "Slide–hold–slide: healing rate of each base seed",
        "base seed",
        "dµ_s/d log10 t_h [per decade]",
    );
    /// Junction lifetimes.
    pub const LIFETIMES: Labels<'static> = Labels::new(
        "Lifetimes of the junctions that broke",
        "lifetime [t0]",
        "junctions [count]",
    );
}

/// The y title of the contact-area panel of [`plot_load`], non-dimensional.
pub const AREA_LABEL: &str = "A_r [fraction of bottom row in contact]";

/// µ(t) of one run: one line per µ definition in `series` (name, values at the
/// times `t`), and a dashed vertical line at `collect_from`, where data
/// collection starts.
///
/// Non-finite values (µ with a zero normal force) break their line instead
/// of failing. Errors when there are no series, no times, a series whose
/// length differs from `t`, no finite point at all, or a file that cannot be
/// written.
pub fn plot_mu_t(
    stem: &Path,
    labels: &Labels,
    t: &[f64],
    series: &[(&str, &[f64])],
    collect_from: Option<f64>,
) -> Result<()> {
    check_series(stem, t, series)?;
    let lines: Vec<(&str, Vec<Polyline>)> = series
        .iter()
        .map(|(name, values)| (*name, finite_runs(t, values)))
        .collect();
    let all = lines
        .iter()
        .flat_map(|(_, runs)| runs.iter().flatten().copied());
    let (xs, ys): (Vec<f64>, Vec<f64>) = all.unzip();
    if xs.is_empty() {
        return Err(input_error(stem, "µ(t): no finite (t, µ) point"));
    }
    let marker = collect_from.filter(|c| c.is_finite());
    let x_range = lin_range(xs.iter().copied().chain(marker));
    let entries = lines.len() + usize::from(marker.is_some());
    let y_range = with_legend_room(lin_range(ys.iter().copied()), entries);
    let fig = MuT {
        labels,
        lines,
        marker,
        steps: Vec::new(),
        dotted: usize::MAX,
        x_range,
        y_range,
    };
    save(stem, SIZE, &fig)
}

/// µ against slip across velocity steps (issue 22): the measured series
/// at the slips `slip`, then the fitted law's own curve `model` (label,
/// (slip, µ) points; a model, so a lone point of it is not drawn), and
/// each step as a dashed vertical line at its slip with its label ("0.3 →
/// 1") under the data. Errors as [`plot_mu_t`].
pub fn plot_mu_slip(
    stem: &Path,
    labels: &Labels,
    slip: &[f64],
    series: &[(&str, &[f64])],
    model: Option<(&str, &[(f64, f64)])>,
    steps: &[(f64, String)],
) -> Result<()> {
    check_series(stem, slip, series)?;
    let mut lines: Vec<(&str, Vec<Polyline>)> = series
        .iter()
        .map(|(name, values)| (*name, finite_runs(slip, values)))
        .collect();
    if let Some((name, points)) = model {
        // In the order given (a step's jump is two points at one slip).
        let runs = points
            .split(|p| !(p.0.is_finite() && p.1.is_finite()))
            .filter(|r| r.len() > 1)
            .map(<[(f64, f64)]>::to_vec)
            .collect();
        lines.push((name, runs));
    }
    let (xs, ys): (Vec<f64>, Vec<f64>) = lines
        .iter()
        .flat_map(|(_, runs)| runs.iter().flatten().copied())
        .unzip();
    if xs.is_empty() {
        return Err(input_error(stem, "µ(slip): no finite (slip, µ) point"));
    }
    let x_range = lin_range(xs.iter().copied());
    let steps: Vec<(f64, String)> = steps
        .iter()
        .filter(|(x, _)| x.is_finite())
        .cloned()
        .collect();
    // Room for the legend above the data, and for the steps' labels under it.
    let entries = lines.len() + usize::from(!steps.is_empty());
    let rows = label_row_count(&steps, x_range);
    let y_range = framed(lin_range(ys.iter().copied()), entries, rows, CHART_PLOT_PX);
    let fig = MuT {
        labels,
        lines,
        marker: None,
        steps,
        dotted: series.len(),
        x_range,
        y_range,
    };
    save(stem, SIZE, &fig)
}

/// µ_d of a run for the µ(t) panels: the mean ± standard error and each
/// window's value with the times it spans.
#[derive(Debug, Clone, PartialEq)]
pub struct MuDMarks {
    pub mean: f64,
    pub sem: Option<f64>,
    /// (t_start, t_end, µ_d of the window).
    pub windows: Vec<(f64, f64, f64)>,
}

/// µ(t) of a run as one panel per definition (issue 12: three noisy
/// series drawn over each other hide each other): each panel the raw
/// samples, light, and their running mean over `smooth` samples, dark; the
/// start of data collection dashed; the first panel (the base force, whose
/// work per distance µ_d is) also µ_d's windows as black steps and its
/// mean ± standard error as a band. Readable in greyscale: one series per
/// panel, lines told apart by weight and dash.
///
/// `spans` marks a protocol in every panel, labelled in the first: a hold
/// (from, to, label) as a shaded band, a velocity step (at, at, label) as
/// a dashed line.
#[allow(clippy::too_many_arguments)]
pub fn plot_mu_t_panels(
    stem: &Path,
    labels: &Labels,
    t: &[f64],
    series: &[(&str, &[f64])],
    collect_from: Option<f64>,
    mu_d: Option<&MuDMarks>,
    smooth: usize,
    spans: &[(f64, f64, String)],
) -> Result<()> {
    check_series(stem, t, series)?;
    let mut panels = Vec::new();
    for (name, values) in series {
        let mean = running_mean(values, smooth.max(1));
        let raw = finite_runs(t, values);
        let smooth_runs = finite_runs(t, &mean);
        let pts: Vec<(f64, f64)> = raw.iter().flatten().copied().collect();
        if pts.is_empty() {
            return Err(input_error(
                stem,
                format!("µ(t): \"{name}\" has no finite point"),
            ));
        }
        // The axis from the smoothed curve and the 2nd–98th percentile of
        // the samples, so that a few impacts do not flatten the rest.
        let mut ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
        ys.sort_by(f64::total_cmp);
        let q = |f: f64| ys[((ys.len() - 1) as f64 * f) as usize];
        let band = lin_range(
            [q(0.02), q(0.98)]
                .into_iter()
                .chain(smooth_runs.iter().flatten().map(|p| p.1)),
        );
        panels.push((*name, raw, smooth_runs, band));
    }
    let x_range = lin_range(
        t.iter()
            .copied()
            .filter(|v| v.is_finite())
            .chain(collect_from),
    );
    // Each panel's range: its data band, with room above for its legend
    // and, in the first, room under it for the protocol's labels; the
    // samples are cut at the band, so that neither covers data.
    let first_entries = 2
        + usize::from(spans.iter().any(|s| s.1 > s.0))
        + usize::from(spans.iter().any(|s| s.1 <= s.0))
        + mu_d.map_or(0, |m| {
            usize::from(m.sem.is_some_and(f64::is_finite)) + usize::from(!m.windows.is_empty())
        })
        + usize::from(collect_from.is_some_and(f64::is_finite));
    let marks: Vec<(f64, &str)> = spans.iter().map(|s| (s.0, s.2.as_str())).collect();
    let rows = label_row_count(&marks, x_range);
    let panels = panels
        .into_iter()
        .enumerate()
        .map(|(k, (name, raw, smooth_runs, band))| {
            let room = if k == 0 {
                (first_entries, rows)
            } else {
                (2, 0)
            };
            (name, clip_runs(&raw, band), smooth_runs, (band, room))
        })
        .collect();
    // Each panel 300 px high; the first higher by what its legend and
    // labels need beyond 100 px, so that its data keep 150 px.
    let (top, bottom) = room_px(first_entries, rows);
    let first = 300 + (top + bottom - 100.0).max(0.0).ceil() as u32;
    let heights: Vec<u32> = (0..series.len())
        .map(|k| if k == 0 { first } else { 300 })
        .collect();
    let marker = collect_from.filter(|c| c.is_finite());
    let fig = MuTPanels {
        heights: heights.clone(),
        labels,
        panels,
        marker,
        x_range,
        mu_d,
        smooth: smooth.max(1),
        spans,
    };
    let h = 60 + heights.iter().sum::<u32>();
    save(stem, (SIZE.0, h), &fig)
}

/// The parts of `runs` inside lo ≤ y ≤ hi, each line cut where it leaves
/// the band (at the crossing, interpolated) and begun again where it
/// returns.
fn clip_runs(runs: &[Polyline], (lo, hi): (f64, f64)) -> Vec<Polyline> {
    let inside = |y: f64| (lo..=hi).contains(&y);
    // Where the segment p → q crosses the band's edge nearer p's side.
    let cross = |p: (f64, f64), q: (f64, f64), edge: f64| {
        let w = (edge - p.1) / (q.1 - p.1);
        (p.0 + w * (q.0 - p.0), edge)
    };
    let edge = |y: f64| if y > hi { hi } else { lo };
    let mut out = Vec::new();
    for run in runs {
        let mut cur: Polyline = Vec::new();
        for (i, &p) in run.iter().enumerate() {
            let prev = i.checked_sub(1).map(|k| run[k]);
            match (prev, inside(p.1)) {
                (Some(o), true) if !inside(o.1) => cur.push(cross(o, p, edge(o.1))),
                (Some(o), false) if inside(o.1) => {
                    cur.push(cross(o, p, edge(p.1)));
                    out.push(std::mem::take(&mut cur));
                }
                _ => {}
            }
            if inside(p.1) {
                cur.push(p);
            }
        }
        if !cur.is_empty() {
            out.push(cur);
        }
    }
    out
}

/// Refuses an empty µ(t) or a series whose length is not t's, naming it.
fn check_series(stem: &Path, t: &[f64], series: &[(&str, &[f64])]) -> Result<()> {
    if t.is_empty() || series.is_empty() {
        return Err(input_error(stem, "µ(t): no data (empty t or no series)"));
    }
    for (name, values) in series {
        if values.len() != t.len() {
            return Err(input_error(
                stem,
                format!(
                    "µ(t): series \"{name}\" has {} values for {} times",
                    values.len(),
                    t.len()
                ),
            ));
        }
    }
    Ok(())
}

/// The mean of each sample and the `n − 1` before it (NaN until there are
/// `n` finite ones in the window).
fn running_mean(v: &[f64], n: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(v.len());
    let (mut sum, mut count) = (0.0, 0usize);
    for (k, &x) in v.iter().enumerate() {
        if x.is_finite() {
            sum += x;
            count += 1;
        }
        if k >= n && v[k - n].is_finite() {
            sum -= v[k - n];
            count -= 1;
        }
        out.push(if count == n.min(k + 1) && k + 1 >= n {
            sum / count as f64
        } else {
            f64::NAN
        });
    }
    out
}

/// µ against velocity on a logarithmic v axis, with error bars, and the fit
/// `µ0 + (a − b) ln(v / v0)` (seed eq. 2.8) with `a − b ± se` in the legend.
///
/// Errors for no points, a non-finite value, `lo > hi`, `v ≤ 0`, or a file
/// that cannot be written.
pub fn plot_mu_v(
    stem: &Path,
    labels: &Labels,
    points: &[ErrPoint],
    fit: Option<&RateFit>,
) -> Result<()> {
    let headline = Series {
        label: "mean ± standard error",
        points,
    };
    plot_mu_v_measures(stem, labels, headline, fit, &[])
}

/// A named set of error-bar points: one measure in a plot of several.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Series<'a> {
    pub label: &'a str,
    pub points: &'a [ErrPoint],
}

/// [`plot_mu_v`] with further measures of µ beside the fitted one: the
/// `headline` points with the fit and its band, and each of `others` with
/// its error bars in its own colour and marker (triangle, square, diamond,
/// hollow circle), each in the legend. An empty series of `others` is left
/// out.
///
/// Errors as [`plot_mu_v`], for any series.
pub fn plot_mu_v_measures(
    stem: &Path,
    labels: &Labels,
    headline: Series,
    fit: Option<&RateFit>,
    others: &[Series],
) -> Result<()> {
    check_points(stem, "µ(v)", headline.points, true)?;
    for o in others.iter().filter(|o| !o.points.is_empty()) {
        check_points(stem, o.label, o.points, true)?;
    }
    let x_range = log_range(
        headline
            .points
            .iter()
            .chain(others.iter().flat_map(|o| o.points))
            .map(|p| p.x),
    );
    let (line, band) = fit
        .map(|f| {
            let (mut curve, mut band) = (vec![], vec![]);
            for v in log_samples(x_range) {
                let x = (v / f.v0).ln();
                let (y, e) = (f.mu0 + f.a_minus_b * x, f.fit.se_at(x));
                curve.push((v, y));
                band.push((v, y - e, y + e));
            }
            let legend = format!(
                "fit ± se band: µ0 + (a − b) ln(v/v0), a − b = {} ± {} (se), µ0 = {}, v0 = {}",
                fmt_num(f.a_minus_b),
                fmt_num(f.a_minus_b_se),
                fmt_num(f.mu0),
                fmt_num(f.v0)
            );
            ((curve, legend), band)
        })
        .unzip();
    let extra = others
        .iter()
        .filter(|o| !o.points.is_empty())
        .zip(EXTRA_MARKERS.iter().cycle())
        .map(|(o, &(marker, color))| Extra {
            label: o.label,
            points: o.points,
            marker,
            color,
        })
        .collect();
    let panel = Panel::new(
        labels.y,
        headline.points,
        headline.label,
        line,
        band,
        x_range,
    )
    .with_extra(extra);
    save_panel(stem, labels, panel, true)
}

/// One panel of [`plot_seed_fits`]: one fitted parameter against the base
/// seed.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedPanel<'a> {
    /// The y title, with the unit.
    pub y_label: &'a str,
    /// The seeds with a valid fit: the value ± its standard error.
    pub valid: Vec<ErrPoint>,
    /// The seeds whose fit is not valid, where they have a value (drawn
    /// hollow, left out of the mean).
    pub rejected: Vec<ErrPoint>,
    /// The mean over the valid seeds and its standard error.
    pub mean: Option<(f64, Option<f64>)>,
}

/// A protocol's fitted parameters for each base seed of a sweep: one panel
/// per parameter (two columns), each seed's value ± its fit's standard
/// error, the seeds whose fit is not valid hollow and grey, and the mean
/// over the valid seeds as a line with its ± standard-error band.
///
/// Errors for no panels, a panel with no point, a non-finite value,
/// `lo > hi`, or a file that cannot be written.
pub fn plot_seed_fits(stem: &Path, labels: &Labels, panels: &[SeedPanel]) -> Result<()> {
    if panels.is_empty() {
        return Err(input_error(stem, "seed fits: no panels"));
    }
    for p in panels {
        if p.valid.is_empty() && p.rejected.is_empty() {
            return Err(input_error(stem, format!("{}: no points", p.y_label)));
        }
        for (what, pts) in [("valid", &p.valid), ("rejected", &p.rejected)] {
            if !pts.is_empty() {
                check_points(stem, &format!("{} ({what})", p.y_label), pts, false)?;
            }
        }
    }
    let x_range = lin_range(
        panels
            .iter()
            .flat_map(|p| p.valid.iter().chain(&p.rejected))
            .map(|p| p.x),
    );
    let x_range = (x_range.0 - 0.5, x_range.1 + 0.5);
    let built: Vec<Panel> = panels
        .iter()
        .map(|p| {
            let mean = p.mean.filter(|m| m.0.is_finite());
            let line = mean.map(|(m, se)| {
                let legend = match se.filter(|s| s.is_finite()) {
                    Some(se) => format!(
                        "mean ± se over the {} valid seeds: {} ± {}",
                        p.valid.len(),
                        fmt_num(m),
                        fmt_num(se)
                    ),
                    None => format!("mean of the {} valid seed: {}", p.valid.len(), fmt_num(m)),
                };
                (vec![(x_range.0, m), (x_range.1, m)], legend)
            });
            let band = mean.and_then(|(m, se)| {
                let se = se.filter(|s| s.is_finite())?;
                Some(vec![
                    (x_range.0, m - se, m + se),
                    (x_range.1, m - se, m + se),
                ])
            });
            let extra = if p.rejected.is_empty() {
                vec![]
            } else {
                vec![Extra {
                    label: "fit not valid (left out of the mean)",
                    points: &p.rejected,
                    marker: Marker::Hollow,
                    color: GREY,
                }]
            };
            // The rejected seeds lie at their own x: no dodge.
            Panel {
                caption: Some(p.y_label),
                dodge: false,
                ..Panel::new(
                    p.y_label,
                    &p.valid,
                    "valid fit ± its se",
                    line,
                    band,
                    x_range,
                )
                .with_extra(extra)
            }
        })
        .collect();
    let cols = built.len().min(2);
    let rows = built.len().div_ceil(cols);
    let size = match built.len() {
        1 => SIZE,
        _ => (1400, 60 + 470 * rows as u32),
    };
    let fig = ErrFigure {
        labels,
        panels: built,
        log_x: false,
        cols,
        integer_x: true,
    };
    save(stem, size, &fig)
}

/// Friction force against normal load with the Amontons fit `F = µ N + F0`,
/// and the real contact area A_r(N) with its linear fit, as two panels side
/// by side in one file (`<stem>.png`, `<stem>.svg`); `labels.y` titles the
/// force axis and `area_label` (e.g. [`AREA_LABEL`]) the area axis. With an
/// empty `area` only the force panel is drawn.
///
/// Errors for no friction points, a non-finite value, `lo > hi`, or a file
/// that cannot be written.
pub fn plot_load(
    stem: &Path,
    labels: &Labels,
    area_label: &str,
    friction: &[ErrPoint],
    area: &[ErrPoint],
    fit: Option<&AmontonsFit>,
) -> Result<()> {
    check_points(stem, "F(N)", friction, false)?;
    if !area.is_empty() {
        check_points(stem, "A_r(N)", area, false)?;
    }
    let x_range = lin_range(friction.iter().chain(area).map(|p| p.x));
    // The fitted line across the axis, its legend `what: slope = … ± …,
    // intercept = … ± … (se)` under the names given.
    let fit_line = |f: &LinearFit, what: &str, slope: &str, intercept: &str| {
        let curve: Vec<(f64, f64)> = [x_range.0, x_range.1]
            .iter()
            .map(|&n| (n, f.intercept + f.slope * n))
            .collect();
        let legend = format!(
            "{what}: {slope} = {} ± {}, {intercept} = {} ± {} (se)",
            fmt_num(f.slope),
            fmt_num(f.slope_se),
            fmt_num(f.intercept),
            fmt_num(f.intercept_se)
        );
        (curve, legend)
    };
    let f_line = fit.map(|a| fit_line(&a.friction, "fit F = µN + F0", "µ", "F0"));
    let a_line = fit
        .and_then(|a| a.area.as_ref())
        .map(|f| fit_line(f, "linear fit", "slope", "intercept"));
    let panel = |caption, y_label, points, line| Panel {
        caption: Some(caption),
        ..Panel::new(
            y_label,
            points,
            "mean ± standard error",
            line,
            None,
            x_range,
        )
    };
    let mut panels = vec![panel("friction force", labels.y, friction, f_line)];
    let size = if area.is_empty() {
        SIZE
    } else {
        panels.push(panel("real area of contact", area_label, area, a_line));
        SIZE_TWO_PANELS
    };
    let cols = panels.len();
    let fig = ErrFigure {
        labels,
        panels,
        log_x: false,
        cols,
        integer_x: false,
    };
    save(stem, size, &fig)
}

/// µ_d against the resolution l0 on a logarithmic l0 axis, with error bars.
///
/// Errors for no points, a non-finite value, `lo > hi`, `l0 ≤ 0`, or a file
/// that cannot be written.
pub fn plot_mu_l0(
    stem: &Path,
    labels: &Labels,
    points: &[ErrPoint],
    change: Option<&Convergence>,
) -> Result<()> {
    check_points(stem, "µ(l0)", points, true)?;
    // The two finest points joined, the change between them in the legend.
    let line = change.map(|c| {
        (
            vec![(c.l0_next, c.mu_next), (c.l0_finest, c.mu_finest)],
            format!(
                "two finest l0 ({} → {}): µ changes by {} %",
                fmt_num(c.l0_next),
                fmt_num(c.l0_finest),
                fmt_num(100.0 * c.relative_change)
            ),
        )
    });
    let x_range = log_range(points.iter().map(|p| p.x));
    // The y axis from the points alone: the line joins two of them.
    let panel = Panel {
        y_range: lin_range(err_extent(points)),
        ..Panel::new(
            labels.y,
            points,
            "mean ± standard error",
            line,
            None,
            x_range,
        )
    };
    save_panel(stem, labels, panel, true)
}

/// The peak static µ after each hold of a slide–hold–slide against the hold
/// time on a logarithmic axis, with the fit µ_s = intercept + rate · log10
/// t_h (`fit` = (intercept, rate, rate's standard error)).
///
/// Errors for no points, a non-finite value, `lo > hi`, `t_h ≤ 0`, or a
/// file that cannot be written.
pub fn plot_healing(
    stem: &Path,
    labels: &Labels,
    points: &[ErrPoint],
    fit: Option<(f64, f64, f64)>,
    label: &str,
) -> Result<()> {
    check_points(stem, "µ_s(t_h)", points, true)?;
    let x_range = log_range(points.iter().map(|p| p.x));
    let line = fit.map(|(c, rate, se)| {
        let curve: Vec<(f64, f64)> = log_samples(x_range)
            .map(|t| (t, c + rate * t.log10()))
            .collect();
        let legend = format!(
            "fit: µ_s = µ_1 + r log10 t_h, r = {} ± {} (se) per decade",
            fmt_num(rate),
            fmt_num(se)
        );
        (curve, legend)
    });
    let panel = Panel::new(labels.y, points, label, line, None, x_range);
    save_panel(stem, labels, panel, true)
}

/// A histogram of the junctions' lifetimes: `bins` of (from, to, count),
/// widths doubling, on a logarithmic lifetime axis (a first bin from 0 is
/// drawn from half its end).
///
/// Errors for no bins, a bin that is not finite or has `to ≤ from` or `to ≤
/// 0`, or a file that cannot be written.
pub fn plot_lifetimes(stem: &Path, labels: &Labels, bins: &[(f64, f64, u64)]) -> Result<()> {
    if bins.is_empty() {
        return Err(input_error(stem, "lifetimes: no bins"));
    }
    if let Some(b) = bins
        .iter()
        .find(|b| !(b.0.is_finite() && b.1.is_finite() && b.1 > b.0 && b.1 > 0.0))
    {
        return Err(input_error(
            stem,
            format!("lifetimes: bin [{}, {}) is not a bin", b.0, b.1),
        ));
    }
    let bars: Vec<(f64, f64, f64)> = bins
        .iter()
        .map(|&(a, b, n)| (if a > 0.0 { a } else { 0.5 * b }, b, n as f64))
        .collect();
    let x_range = log_range(bars.iter().flat_map(|b| [b.0, b.1]));
    let top = bars.iter().fold(0.0f64, |m, b| m.max(b.2)).max(1.0);
    let fig = Histogram {
        labels,
        bars,
        x_range,
        y_max: 1.15 * top,
    };
    save(stem, SIZE, &fig)
}

struct Histogram<'a> {
    labels: &'a Labels<'a>,
    bars: Vec<(f64, f64, f64)>,
    x_range: (f64, f64),
    y_max: f64,
}

impl Figure for Histogram<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(msg)?;
        let (x0, x1) = self.x_range;
        let mut chart = chart_builder(root, self.labels.title)
            .build_cartesian_2d((x0..x1).log_scale(), 0.0..self.y_max)
            .map_err(msg)?;
        draw_mesh(&mut chart, self.labels.x, self.labels.y, true)?;
        draw_log_ticks(root, &mut chart, &LogTicks::new(self.x_range))?;
        let color = PALETTE[0];
        // The bars filled, then their outlines.
        for style in [color.mix(0.6).filled(), color.stroke_width(1)] {
            chart
                .draw_series(
                    self.bars
                        .iter()
                        .map(|&(a, b, n)| Rectangle::new([(a, 0.0), (b, n)], style)),
                )
                .map_err(msg)?;
        }
        Ok(())
    }
}

/// Something that draws itself on any plotters backend, so that the PNG and
/// the SVG come from the same code.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Draws `fig` as `stem.png` and `stem.svg`, each written whole or not at
/// all (the PNG through a temporary `stem.tmp.png`, renamed into place; the
/// SVG drawn in memory), so a full disk leaves neither a torn plot nor a
/// temporary file.
fn save(stem: &Path, size: (u32, u32), fig: &impl Figure) -> Result<()> {
    ensure_font(stem)?;
    let png = with_suffix(stem, "png");
    let tmp = with_suffix(stem, "tmp.png");
    let drawn = {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        fig.draw(&root).and_then(|()| root.present().map_err(msg))
    };
    let placed = drawn
        .map_err(|m| output_error(&png, m))
        .and_then(|()| std::fs::rename(&tmp, &png).map_err(|e| Error::write(&png, e)));
    if let Err(e) = placed {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    let svg = with_suffix(stem, "svg");
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| root.present().map_err(msg))
            .map_err(|m| output_error(&svg, m))?;
    }
    crate::output::write_atomic(&svg, text.as_bytes())
}

fn ensure_font(stem: &Path) -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(output_error(
            stem,
            "the embedded font assets/DejaVuSans.ttf could not be loaded",
        ))
    }
}

fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s = OsString::from(stem.as_os_str());
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

fn msg(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn output_error(path: &Path, message: impl Into<String>) -> Error {
    Error::Output {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn input_error(stem: &Path, message: impl Into<String>) -> Error {
    output_error(stem, format!("cannot plot: {}", message.into()))
}

fn check_points(stem: &Path, what: &str, points: &[ErrPoint], log_x: bool) -> Result<()> {
    if points.is_empty() {
        return Err(input_error(stem, format!("{what}: no points")));
    }
    for (i, p) in points.iter().enumerate() {
        let problem = if ![p.x, p.y, p.lo, p.hi].iter().all(|v| v.is_finite()) {
            Some("a value is NaN or infinite")
        } else if p.lo > p.hi {
            Some("the error bar has lo > hi")
        } else if log_x && p.x <= 0.0 {
            Some("x must be positive on a log axis")
        } else {
            None
        };
        if let Some(problem) = problem {
            return Err(input_error(
                stem,
                format!(
                    "{what}: point {i} (x = {}, y = {}, lo = {}, hi = {}): {problem}",
                    p.x, p.y, p.lo, p.hi
                ),
            ));
        }
    }
    Ok(())
}

fn err_extent(points: &[ErrPoint]) -> impl Iterator<Item = f64> + '_ {
    points.iter().flat_map(|p| [p.y, p.lo, p.hi])
}

/// The stretches of consecutive finite points of one series, each thinned
/// to about `MAX_SAMPLES` points in all by keeping, per time bucket, its
/// extremes and the stretch's own ends. A stretch never spans a non-finite
/// value, and one of two or more samples keeps two or more points, so only
/// a genuinely lone sample is drawn as a dot.
fn finite_runs(t: &[f64], values: &[f64]) -> Vec<Polyline> {
    let bucket = t.len().div_ceil(MAX_SAMPLES / 2).max(1);
    let mut runs = vec![];
    let mut stretch: Vec<(usize, f64, f64)> = vec![];
    let mut flush = |stretch: &mut Vec<(usize, f64, f64)>| {
        if stretch.is_empty() {
            return;
        }
        let mut pts: Vec<(f64, f64)> = vec![];
        let (first, last) = (stretch[0], stretch[stretch.len() - 1]);
        for chunk in stretch.chunk_by(|a, b| a.0 / bucket == b.0 / bucket) {
            let lo = chunk.iter().min_by(|a, b| a.2.total_cmp(&b.2));
            let hi = chunk.iter().max_by(|a, b| a.2.total_cmp(&b.2));
            pts.extend(lo.into_iter().chain(hi).map(|p| (p.1, p.2)));
        }
        pts.push((first.1, first.2));
        pts.push((last.1, last.2));
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        pts.dedup();
        runs.push(pts);
        stretch.clear();
    };
    for (i, (&x, &y)) in t.iter().zip(values).enumerate() {
        if x.is_finite() && y.is_finite() {
            stretch.push((i, x, y));
        } else {
            flush(&mut stretch);
        }
    }
    flush(&mut stretch);
    runs
}

/// A linear axis range around finite values, 5% padding each side; equal
/// values get ±10% of their size (±1 around zero).
fn lin_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()) || span == 0.0 {
        let pad = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        (lo - pad, hi + pad)
    } else {
        (lo - 0.05 * span, hi + 0.05 * span)
    }
}

/// A log axis range around positive values: 5% of the span (in log) padding
/// each side, widened to at least a decade so it holds a power of ten (the
/// only place plotters puts a labelled tick when the range is narrow).
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (0.1, 10.0);
    }
    let (l, h) = (lo.log10(), hi.log10());
    let pad = 0.05 * (h - l);
    // Any interval longer than 1 in log10 holds a power of ten, so a
    // narrow range is widened (about its centre) to a little over a decade.
    let half = (0.5 * (h - l) + pad).max(0.51);
    let c = 0.5 * (l + h);
    let (l, h) = (c - half, c + half);
    (10f64.powf(l), 10f64.powf(h))
}

/// Raises the top of a y range to leave room for a legend of `entries` lines
/// in the upper left corner, above the data.
fn with_legend_room((lo, hi): (f64, f64), entries: usize) -> (f64, f64) {
    (lo, hi + (hi - lo) * (0.02 + 0.06 * entries as f64))
}

/// The width of the plotting area of a [`SIZE`] chart, in pixels (less
/// the label area and margins), and of one character of a step's label.
const PLOT_WIDTH_PX: f64 = 850.0;
const LABEL_CHAR_PX: f64 = 8.5;

/// The row (0 = lowest) of each protocol label at `x` (in the order
/// given): the lowest row where it clears, by a gap, the labels already
/// placed, so that labels of short holds or close steps stack instead of
/// overlapping.
fn label_rows<'a>(
    labels: impl Iterator<Item = (f64, &'a str)>,
    (x0, x1): (f64, f64),
) -> Vec<usize> {
    let px = |x: f64| (x - x0) / (x1 - x0) * PLOT_WIDTH_PX;
    let mut ends: Vec<f64> = Vec::new();
    labels
        .map(|(x, text)| {
            let (left, width) = (px(x), (text.chars().count() + 1) as f64 * LABEL_CHAR_PX);
            let row = ends
                .iter()
                .position(|&e| left > e + 6.0)
                .unwrap_or(ends.len());
            if row == ends.len() {
                ends.push(0.0);
            }
            ends[row] = left + width;
            row
        })
        .collect()
}

/// The height in pixels of one row of protocol labels, and of one legend
/// line (with the box's padding once).
const LABEL_ROW_PX: f64 = 20.0;
const LEGEND_LINE_PX: f64 = 23.0;
const LEGEND_PAD_PX: f64 = 16.0;

/// The rows the labels of `marks` (x, label) take ([`label_rows`]).
fn label_row_count<S: AsRef<str>>(marks: &[(f64, S)], x_range: (f64, f64)) -> usize {
    let rows = label_rows(marks.iter().map(|(x, l)| (*x, l.as_ref())), x_range);
    rows.iter().max().map_or(0, |&r| r + 1)
}

/// The y range of a plotting area `height_px` tall that shows the data
/// band `(lo, hi)` with room above it for a legend of `entries` lines (in
/// the upper left corner) and under it for `rows` rows of protocol labels,
/// so that neither covers the data.
fn framed((lo, hi): (f64, f64), entries: usize, rows: usize, height_px: f64) -> (f64, f64) {
    let (top, bottom) = room_px(entries, rows);
    // The data keep at least 40 px (a figure too small for its legend).
    let data = (height_px - top - bottom).max(40.0);
    let per_px = (hi - lo) / data;
    (lo - bottom * per_px, hi + top * per_px)
}

/// The pixels a legend of `entries` lines takes above the data and `rows`
/// rows of labels under it.
fn room_px(entries: usize, rows: usize) -> (f64, f64) {
    let top = if entries > 0 {
        LEGEND_PAD_PX + LEGEND_LINE_PX * entries as f64
    } else {
        0.0
    };
    let bottom = if rows > 0 {
        6.0 + LABEL_ROW_PX * rows as f64
    } else {
        0.0
    };
    (top, bottom)
}

/// The plotting height in pixels of a [`SIZE`] chart (less the caption,
/// the margins and the x labels).
const CHART_PLOT_PX: f64 = 560.0;

/// 200 points spread evenly in log over the range, for drawing a curve.
fn log_samples((lo, hi): (f64, f64)) -> impl Iterator<Item = f64> {
    let (l, h) = (lo.ln(), hi.ln());
    (0..=200).map(move |i| (l + (h - l) * i as f64 / 200.0).exp())
}

/// A short label for a number: at most 4 significant digits, exponent form
/// outside [1e-3, 1e5).
/// A number to four significant digits (scientific beyond 1e-3 … 1e5),
/// as the ticks and legends write it.
pub fn fmt_num(v: f64) -> String {
    // Tick positions like 0.1 − 0.1 come out as ±1e-17: that is zero.
    if v.abs() < 1e-12 {
        return "0".into();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor();
    if !(-3.0..5.0).contains(&mag) {
        let s = format!("{v:.3e}");
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim_zeros(m)),
            None => s,
        }
    } else {
        let decimals = (3.0 - mag).max(0.0) as usize;
        trim_zeros(&format!("{v:.decimals$}")).to_string()
    }
}

fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

fn tick(v: &f64) -> String {
    fmt_num(*v)
}

/// Ticks of a log axis, drawn by this module rather than plotters, which
/// labels nothing below the first power of ten in the range and crowds the
/// labels near the next one.
struct LogTicks {
    /// Labelled, with a darker grid line.
    major: Vec<f64>,
    /// Grid line only.
    minor: Vec<f64>,
}

impl LogTicks {
    /// Labels at mantissas chosen by the number of decades, so they stay at
    /// least ~80 px apart on a ~850 px axis; every 1…9 × 10^k gets a grid line
    /// up to 8 decades.
    fn new((lo, hi): (f64, f64)) -> Self {
        let decades = (hi / lo).log10();
        let (mantissas, step): (&[f64], i32) = if decades <= 1.5 {
            (&[1.0, 2.0, 3.0, 5.0, 7.0], 1)
        } else if decades <= 3.0 {
            (&[1.0, 2.0, 5.0], 1)
        } else {
            (&[1.0], (decades / 8.0).ceil().max(1.0) as i32)
        };
        let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
        let (mut major, mut minor) = (vec![], vec![]);
        for k in k0..=k1 {
            let decade = 10f64.powi(k);
            for m in 1..=9 {
                let v = m as f64 * decade;
                if !inside(v) {
                    continue;
                }
                if mantissas.contains(&(m as f64)) && (m > 1 || k.rem_euclid(step) == 0) {
                    major.push(v);
                } else if decades <= 8.0 {
                    minor.push(v);
                }
            }
        }
        LogTicks { major, minor }
    }
}

fn caption_font() -> TextStyle<'static> {
    (FAMILY, 28).into_font().into()
}

fn label_font() -> TextStyle<'static> {
    (FAMILY, 18).into_font().into()
}

fn desc_font() -> TextStyle<'static> {
    (FAMILY, 22).into_font().into()
}

fn legend_font() -> TextStyle<'static> {
    (FAMILY, 17).into_font().into()
}

/// Axes, mesh and axis titles, the same on every plot.
fn draw_mesh<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    x_desc: &str,
    y_desc: &str,
    own_x_ticks: bool,
) -> Result<(), String>
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let no_label = |_: &f64| String::new();
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(label_font())
        .axis_desc_style(desc_font())
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .light_line_style(LIGHT_GRID)
        .bold_line_style(BOLD_GRID);
    if own_x_ticks {
        mesh.disable_x_mesh()
            .x_label_formatter(&no_label)
            .set_tick_mark_size(LabelAreaPosition::Bottom, 0);
    }
    mesh.draw().map_err(msg)
}

/// Draws `ticks` on the log x axis of `chart`: grid lines in the plot, tick
/// marks and labels below it, in the label area of `area`.
fn draw_log_ticks<DB, Y>(
    area: &DrawingArea<DB, Shift>,
    chart: &mut ChartContext<'_, DB, Cartesian2d<LogCoord<f64>, Y>>,
    ticks: &LogTicks,
) -> Result<(), String>
where
    DB: DrawingBackend,
    Y: Ranged<ValueType = f64>,
{
    let y = chart.y_range();
    let (y0, y1) = (y.start, y.end);
    for (values, color) in [(&ticks.minor, LIGHT_GRID), (&ticks.major, BOLD_GRID)] {
        chart
            .draw_series(
                values
                    .iter()
                    .map(|&v| PathElement::new(vec![(v, y0), (v, y1)], color)),
            )
            .map_err(msg)?;
    }
    let (bx, by) = area.get_base_pixel();
    let label_style = label_font().pos(Pos::new(HPos::Center, VPos::Top));
    for &v in &ticks.major {
        let (px, py) = chart.backend_coord(&(v, y0));
        let (px, py) = (px - bx, py - by);
        area.draw(&PathElement::new(vec![(px, py), (px, py + 6)], BLACK))
            .map_err(msg)?;
        area.draw(&Text::new(fmt_num(v), (px, py + 9), label_style.clone()))
            .map_err(msg)?;
    }
    Ok(())
}

fn draw_legend<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(legend_font())
        .background_style(WHITE.mix(0.85))
        .border_style(GREY)
        .draw()
        .map_err(msg)
}

/// A chart on `area` with the plots' caption font, margins and label areas.
fn chart_builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.caption(caption, caption_font())
        .margin(20)
        .margin_right(40)
        .x_label_area_size(60)
        .y_label_area_size(90);
    b
}

/// A legend key: a short line in `style`.
fn line_key(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style)
}

type LinChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The stretches of one series as lines in `style`, with one legend entry
/// (`label`, its key in `key`) however many there are; a lone sample as a
/// dot filled with `dot`, if given.
fn draw_runs<'a, DB: DrawingBackend + 'a>(
    chart: &mut LinChart<'a, DB>,
    runs: &[Polyline],
    style: ShapeStyle,
    key: ShapeStyle,
    label: &str,
    dot: Option<ShapeStyle>,
) -> Result<(), String> {
    let mut labelled = false;
    for run in runs {
        let anno = match dot.filter(|_| run.len() == 1) {
            Some(fill) => chart
                .draw_series(run.iter().map(|&p| Circle::new(p, 3, fill)))
                .map_err(msg)?,
            None => chart
                .draw_series(LineSeries::new(run.iter().copied(), style))
                .map_err(msg)?,
        };
        if !labelled {
            anno.label(label).legend(line_key(key));
            labelled = true;
        }
    }
    Ok(())
}

/// The dashed line at `tc`, where data collection starts, across `y`; in
/// the legend when `labelled`.
fn draw_marker<'a, DB: DrawingBackend + 'a>(
    chart: &mut LinChart<'a, DB>,
    tc: f64,
    (y0, y1): (f64, f64),
    labelled: bool,
) -> Result<(), String> {
    let style = ShapeStyle::from(&BLACK).stroke_width(2);
    let anno = chart
        .draw_series(DashedLineSeries::new([(tc, y0), (tc, y1)], 10, 6, style))
        .map_err(msg)?;
    if labelled {
        anno.label(format!("data collection from t = {}", fmt_num(tc)))
            .legend(line_key(style));
    }
    Ok(())
}

struct MuT<'a> {
    labels: &'a Labels<'a>,
    lines: Vec<(&'a str, Vec<Polyline>)>,
    marker: Option<f64>,
    /// Velocity steps: (x, label), dashed and labelled.
    steps: Vec<(f64, String)>,
    /// The first `dotted` series are samples, whose lone finite points are
    /// marked; the others are model curves, whose lone points are not drawn.
    dotted: usize,
    x_range: (f64, f64),
    y_range: (f64, f64),
}

impl Figure for MuT<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(msg)?;
        let mut chart = chart_builder(root, self.labels.title)
            .build_cartesian_2d(
                self.x_range.0..self.x_range.1,
                self.y_range.0..self.y_range.1,
            )
            .map_err(msg)?;
        draw_mesh(&mut chart, self.labels.x, self.labels.y, false)?;
        for (k, (name, runs)) in self.lines.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let (style, key) = (color.stroke_width(2), color.stroke_width(3));
            // A lone finite sample has no line to draw: mark it.
            let dot = (k < self.dotted).then(|| color.filled());
            let runs: Vec<Polyline> = runs
                .iter()
                .filter(|r| dot.is_some() || r.len() > 1)
                .cloned()
                .collect();
            draw_runs(&mut chart, &runs, style, key, name, dot)?;
        }
        if let Some(tc) = self.marker {
            draw_marker(&mut chart, tc, self.y_range, true)?;
        }
        let spans: Vec<(f64, f64, String)> = self
            .steps
            .iter()
            .map(|(x, l)| (*x, *x, l.clone()))
            .collect();
        draw_spans(&mut chart, &spans, self.y_range, true)?;
        draw_legend(&mut chart)
    }
}

/// One panel of [`MuTPanels`]: name, raw runs, smoothed runs, y range.
/// The last: the data band, and the room it needs (legend lines, rows of
/// labels: [`framed`]).
type SeriesPanel<'a> = (
    &'a str,
    Vec<Polyline>,
    Vec<Polyline>,
    ((f64, f64), (usize, usize)),
);

struct MuTPanels<'a> {
    /// Each panel's height in pixels.
    heights: Vec<u32>,
    labels: &'a Labels<'a>,
    panels: Vec<SeriesPanel<'a>>,
    marker: Option<f64>,
    x_range: (f64, f64),
    mu_d: Option<&'a MuDMarks>,
    smooth: usize,
    spans: &'a [(f64, f64, String)],
}

/// A protocol's holds (shaded) and velocity steps (dashed) across a
/// panel, labelled and in the legend when `labelled`.
fn draw_spans<'a, DB: DrawingBackend + 'a>(
    chart: &mut LinChart<'a, DB>,
    spans: &[(f64, f64, String)],
    (y0, y1): (f64, f64),
    labelled: bool,
) -> Result<(), String> {
    let shade = RGBColor(230, 159, 0).mix(0.18).filled();
    let line = ShapeStyle::from(&BLACK).stroke_width(1);
    let (mut held, mut stepped) = (false, false);
    let x_range = {
        let r = chart.x_range();
        (r.start, r.end)
    };
    let rows = label_rows(spans.iter().map(|(a, _, l)| (*a, l.as_str())), x_range);
    let per_px = (y1 - y0) / f64::from(chart.plotting_area().dim_in_pixel().1.max(1));
    for ((a, b, label), row) in spans.iter().zip(rows) {
        if b > a {
            let anno = chart
                .draw_series([Rectangle::new([(*a, y0), (*b, y1)], shade)])
                .map_err(msg)?;
            if labelled && !held {
                anno.label("hold (load point at rest)")
                    .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 24, y + 5)], shade));
                held = true;
            }
        } else {
            let anno = chart
                .draw_series(DashedLineSeries::new([(*a, y0), (*a, y1)], 6, 4, line))
                .map_err(msg)?;
            if labelled && !stepped {
                anno.label("velocity step (v before → after)")
                    .legend(line_key(line));
                stepped = true;
            }
        }
        if labelled {
            chart
                .draw_series(std::iter::once(Text::new(
                    format!(" {label}"),
                    (*a, y0 + (4.0 + LABEL_ROW_PX * (row + 1) as f64) * per_px),
                    ("sans-serif", 15).into_font(),
                )))
                .map_err(msg)?;
        }
    }
    Ok(())
}

impl Figure for MuTPanels<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(msg)?;
        let root = root
            .titled(self.labels.title, caption_font())
            .map_err(msg)?;
        // The panels' heights, scaled to the area under the title.
        let total = f64::from(self.heights.iter().sum::<u32>().max(1));
        let scale = f64::from(root.dim_in_pixel().1) / total;
        let breaks: Vec<i32> = self
            .heights
            .iter()
            .scan(0, |sum, h| {
                *sum += h;
                Some((f64::from(*sum) * scale).round() as i32)
            })
            .take(self.heights.len().saturating_sub(1))
            .collect();
        let areas = root.split_by_breakpoints([0i32; 0], &breaks);
        let raw_color = RGBColor(150, 150, 150);
        for (k, ((name, raw, smooth, (band, room)), area)) in
            self.panels.iter().zip(&areas).enumerate()
        {
            let last = k + 1 == self.panels.len();
            let x_labels = if last { 60 } else { 30 };
            // The plotting height: the panel's less its margins and x labels.
            let px = f64::from(area.dim_in_pixel().1) - 20.0 - f64::from(x_labels);
            let y_range = &framed(*band, room.0, room.1, px);
            let mut chart = ChartBuilder::on(area)
                .margin(10)
                .margin_right(40)
                .x_label_area_size(x_labels)
                .y_label_area_size(90)
                .build_cartesian_2d(self.x_range.0..self.x_range.1, y_range.0..y_range.1)
                .map_err(msg)?;
            draw_mesh(
                &mut chart,
                if last { self.labels.x } else { "" },
                name,
                false,
            )?;
            draw_spans(&mut chart, self.spans, *y_range, k == 0)?;
            if k == 0 {
                if let Some(m) = self.mu_d {
                    if let Some(se) = m.sem.filter(|s| s.is_finite()) {
                        let (t0, t1) = m
                            .windows
                            .first()
                            .zip(m.windows.last())
                            .map_or(self.x_range, |(a, b)| (a.0, b.1));
                        chart
                            .draw_series([Rectangle::new(
                                [(t0, m.mean - se), (t1, m.mean + se)],
                                BLACK.mix(0.15).filled(),
                            )])
                            .map_err(msg)?
                            .label(format!(
                                "µ_d = {} ± {} (mean ± se of {} windows)",
                                fmt_num(m.mean),
                                fmt_num(se),
                                m.windows.len()
                            ))
                            .legend(|(x, y)| {
                                Rectangle::new(
                                    [(x, y - 5), (x + 24, y + 5)],
                                    BLACK.mix(0.15).filled(),
                                )
                            });
                    }
                    let steps: Vec<(f64, f64)> = m
                        .windows
                        .iter()
                        .flat_map(|&(a, b, v)| [(a, v), (b, v)])
                        .collect();
                    if !steps.is_empty() {
                        chart
                            .draw_series(LineSeries::new(steps, BLACK.stroke_width(3)))
                            .map_err(msg)?
                            .label("µ_d of each window (work per distance)")
                            .legend(line_key(BLACK.stroke_width(3)));
                    }
                }
            }
            let (thin, key) = (raw_color.stroke_width(1), raw_color.stroke_width(2));
            draw_runs(&mut chart, raw, thin, key, "samples", None)?;
            let (dark, key) = (PALETTE[0].stroke_width(2), PALETTE[0].stroke_width(3));
            let label = format!("running mean of {} samples", self.smooth);
            draw_runs(&mut chart, smooth, dark, key, &label, None)?;
            if let Some(tc) = self.marker {
                draw_marker(&mut chart, tc, *y_range, k == 0)?;
            }
            draw_legend(&mut chart)?;
        }
        Ok(())
    }
}

/// The marker of a further series of error-bar points.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Marker {
    Triangle,
    Square,
    Diamond,
    /// An unfilled circle.
    Hollow,
}

impl Marker {
    /// The outline in pixels about the point.
    fn outline(self) -> Vec<(i32, i32)> {
        match self {
            Marker::Triangle => vec![(0, -7), (7, 5), (-7, 5)],
            Marker::Square => vec![(-5, -5), (5, -5), (5, 5), (-5, 5)],
            Marker::Diamond => vec![(0, -7), (7, 0), (0, 7), (-7, 0)],
            Marker::Hollow => (0..=16)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 16.0;
                    (
                        (6.0 * a.cos()).round() as i32,
                        (6.0 * a.sin()).round() as i32,
                    )
                })
                .collect(),
        }
    }
}

/// The markers and colours of further series, in turn: distinct from the
/// first series' filled blue circles and from the fit's red.
const EXTRA_MARKERS: [(Marker, RGBColor); 4] = [
    (Marker::Triangle, PALETTE[2]),
    (Marker::Square, PALETTE[3]),
    (Marker::Diamond, PALETTE[4]),
    (Marker::Hollow, PALETTE[5]),
];

/// A further series of error-bar points in a panel.
struct Extra<'a> {
    label: &'a str,
    points: &'a [ErrPoint],
    marker: Marker,
    color: RGBColor,
}

/// One set of axes with error-bar points and an optional fitted curve.
struct Panel<'a> {
    caption: Option<&'a str>,
    y_label: &'a str,
    points: &'a [ErrPoint],
    points_label: &'a str,
    /// The curve and its legend entry.
    line: Option<(Vec<(f64, f64)>, String)>,
    /// A band about the curve: (x, lo, hi).
    band: Option<Vec<(f64, f64, f64)>>,
    /// Further series, drawn under `points`.
    extra: Vec<Extra<'a>>,
    /// Draw the series side by side, a few pixels apart (they share their
    /// x values).
    dodge: bool,
    x_range: (f64, f64),
    y_range: (f64, f64),
}

impl<'a> Panel<'a> {
    /// A panel without a caption whose y range holds the points with their
    /// error bars, the curve and the band.
    fn new(
        y_label: &'a str,
        points: &'a [ErrPoint],
        points_label: &'a str,
        line: Option<(Vec<(f64, f64)>, String)>,
        band: Option<Vec<(f64, f64, f64)>>,
        x_range: (f64, f64),
    ) -> Self {
        let y_range = lin_range(
            err_extent(points).chain(
                line.iter()
                    .flat_map(|(c, _)| c.iter().map(|p| p.1))
                    .chain(band.iter().flatten().flat_map(|b| [b.1, b.2])),
            ),
        );
        Panel {
            caption: None,
            y_label,
            points,
            points_label,
            line,
            band,
            extra: vec![],
            dodge: false,
            x_range,
            y_range,
        }
    }

    /// The panel with the further series `extra`, drawn beside its points
    /// (dodged), its y range widened to hold them.
    fn with_extra(self, extra: Vec<Extra<'a>>) -> Self {
        let y_range = lin_range(
            [self.y_range.0, self.y_range.1]
                .into_iter()
                .chain(extra.iter().flat_map(|e| err_extent(e.points))),
        );
        // lin_range pads again: keep the first range where nothing was added.
        let y_range = if extra.is_empty() {
            self.y_range
        } else {
            y_range
        };
        Panel {
            extra,
            y_range,
            dodge: true,
            ..self
        }
    }
}

/// Panels under one title, `cols` to a row, on a linear or log x axis.
struct ErrFigure<'a> {
    labels: &'a Labels<'a>,
    panels: Vec<Panel<'a>>,
    log_x: bool,
    cols: usize,
    /// Label only the whole numbers of the x axis (base seeds).
    integer_x: bool,
}

/// Draws one panel under the plot's title, at [`SIZE`].
fn save_panel(stem: &Path, labels: &Labels, panel: Panel, log_x: bool) -> Result<()> {
    let panels = vec![panel];
    save(
        stem,
        SIZE,
        &ErrFigure {
            labels,
            panels,
            log_x,
            cols: 1,
            integer_x: false,
        },
    )
}

impl Figure for ErrFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(msg)?;
        let several = self.panels.len() > 1;
        // With several panels the title goes above all of them and each panel
        // gets its own caption.
        let body = if several {
            root.margin(12, 0, 0, 0)
                .titled(self.labels.title, caption_font())
                .map_err(msg)?
        } else {
            root.clone()
        };
        let cols = self.cols.clamp(1, self.panels.len().max(1));
        let areas = body.split_evenly((self.panels.len().div_ceil(cols), cols));
        for (area, panel) in areas.iter().zip(&self.panels) {
            let caption = if several {
                panel.caption.unwrap_or("")
            } else {
                self.labels.title
            };
            let entries = 1 + usize::from(panel.line.is_some()) + panel.extra.len();
            // At least the room the legend's lines take of a small panel.
            let plot_px = f64::from(area.dim_in_pixel().1).max(200.0) - 140.0;
            let (y0, y1) = with_legend_room(panel.y_range, entries);
            let share = ((24 * entries + 16) as f64 / plot_px).min(0.6);
            let (lo, hi) = panel.y_range;
            let y1 = y1.max(hi + (hi - lo) * share / (1.0 - share));
            let y = y0..y1;
            let (x0, x1) = panel.x_range;
            if self.log_x {
                let mut chart = chart_builder(area, caption)
                    .build_cartesian_2d((x0..x1).log_scale(), y)
                    .map_err(msg)?;
                draw_mesh(&mut chart, self.labels.x, panel.y_label, true)?;
                draw_log_ticks(area, &mut chart, &LogTicks::new(panel.x_range))?;
                draw_panel_data(&mut chart, panel)?;
            } else {
                let mut chart = chart_builder(area, caption)
                    .build_cartesian_2d(x0..x1, y)
                    .map_err(msg)?;
                if self.integer_x {
                    draw_integer_mesh(&mut chart, self.labels.x, panel.y_label, panel.x_range)?;
                } else {
                    draw_mesh(&mut chart, self.labels.x, panel.y_label, false)?;
                }
                draw_panel_data(&mut chart, panel)?;
            }
        }
        Ok(())
    }
}

/// [`draw_mesh`] with a label at each whole number of the x range, and
/// none between.
fn draw_integer_mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut LinChart<'a, DB>,
    x_desc: &str,
    y_desc: &str,
    (x0, x1): (f64, f64),
) -> Result<(), String> {
    let whole = |v: &f64| {
        if (v - v.round()).abs() < 1e-6 {
            format!("{}", v.round() as i64)
        } else {
            String::new()
        }
    };
    let labels = ((x1 - x0).floor() as usize + 1).clamp(2, 24);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(label_font())
        .axis_desc_style(desc_font())
        .x_labels(labels)
        .x_label_formatter(&whole)
        .y_label_formatter(&tick)
        .light_line_style(LIGHT_GRID)
        .bold_line_style(BOLD_GRID)
        .draw()
        .map_err(msg)
}

/// Error bars of `points` in `bar`, with caps a fixed number of pixels
/// wide (so they look the same on a log axis), `dx` pixels to the right of
/// the points (series at the same x drawn side by side).
fn draw_error_bars<'a, DB, X>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
    points: &[ErrPoint],
    bar: ShapeStyle,
    dx: i32,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
{
    let bars: Vec<_> = points
        .iter()
        .map(|p| {
            let py = |y: f64| chart.backend_coord(&(p.x, y)).1;
            let (lo, hi) = (py(p.lo) - py(p.y), py(p.hi) - py(p.y));
            EmptyElement::at((p.x, p.y))
                + PathElement::new(vec![(dx, lo), (dx, hi)], bar)
                + PathElement::new(vec![(dx - 6, lo), (dx + 6, lo)], bar)
                + PathElement::new(vec![(dx - 6, hi), (dx + 6, hi)], bar)
        })
        .collect();
    chart.draw_series(bars).map_err(msg)?;
    Ok(())
}

/// A further series: its error bars, thinner than the first series', and
/// its markers, `dx` pixels to the right, with a legend entry.
fn draw_extra<'a, DB, X>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
    e: &Extra,
    dx: i32,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
{
    draw_error_bars(chart, e.points, e.color.stroke_width(1), dx)?;
    let key = e.marker.outline();
    let outline: Vec<(i32, i32)> = key.iter().map(|&(a, b)| (a + dx, b)).collect();
    let style = match e.marker {
        Marker::Hollow => e.color.stroke_width(2),
        _ => e.color.filled(),
    };
    let shift = |o: &[(i32, i32)], (x, y): (i32, i32)| -> Vec<(i32, i32)> {
        o.iter().map(|&(a, b)| (x + 12 + a, y + b)).collect()
    };
    if e.marker == Marker::Hollow {
        chart
            .draw_series(
                e.points.iter().map(|p| {
                    EmptyElement::at((p.x, p.y)) + PathElement::new(outline.clone(), style)
                }),
            )
            .map_err(msg)?
            .label(e.label)
            .legend(move |c| PathElement::new(shift(&key, c), style));
    } else {
        chart
            .draw_series(
                e.points
                    .iter()
                    .map(|p| EmptyElement::at((p.x, p.y)) + Polygon::new(outline.clone(), style)),
            )
            .map_err(msg)?
            .label(e.label)
            .legend(move |c| Polygon::new(shift(&key, c), style));
    }
    Ok(())
}

/// The error-bar points, the fitted curve and the legend of one panel.
fn draw_panel_data<'a, DB, X>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, RangedCoordf64>>,
    panel: &Panel,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
{
    // The band and the curve first, so that the points stay on top.
    if let Some(band) = &panel.band {
        let poly: Vec<(f64, f64)> = band
            .iter()
            .map(|b| (b.0, b.1))
            .chain(band.iter().rev().map(|b| (b.0, b.2)))
            .filter(|p| p.1.is_finite())
            .collect();
        chart
            .draw_series([Polygon::new(poly, FIT_COLOR.mix(0.15).filled())])
            .map_err(msg)?;
    }
    if let Some((curve, legend)) = &panel.line {
        let style = FIT_COLOR.stroke_width(2);
        chart
            .draw_series(LineSeries::new(curve.iter().copied(), style))
            .map_err(msg)?
            .label(legend.as_str())
            .legend(line_key(style));
    }
    // Side by side: the first series at its x, the others 10, −10, 20, …
    // pixels off it.
    let dx = |k: usize| -> i32 {
        if !panel.dodge || k == 0 {
            return 0;
        }
        let step = 10 * k.div_ceil(2) as i32;
        if k % 2 == 1 {
            step
        } else {
            -step
        }
    };
    for (k, e) in panel.extra.iter().enumerate() {
        draw_extra(chart, e, dx(k + 1))?;
    }
    let color = PALETTE[0];
    draw_error_bars(chart, panel.points, color.stroke_width(2), 0)?;
    chart
        .draw_series(
            panel
                .points
                .iter()
                .map(|p| Circle::new((p.x, p.y), 5, color.filled())),
        )
        .map_err(msg)?
        .label(panel.points_label)
        .legend(move |(x, y)| Circle::new((x + 12, y), 5, color.filled()));
    draw_legend(chart)
}

#[cfg(test)]
mod tests {
    use super::finite_runs;

    /// Thinning never joins points across a gap, and never leaves a stretch
    /// of several samples as a single dot.
    #[test]
    fn finite_runs_split_at_gaps_and_keep_lines_lines() {
        let n = 20_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        // Gaps at the starts, middles and ends of buckets (bucket = 10
        // samples here), one lone sample, and a two-sample stretch.
        let gaps = [0, 15, 16, 41, 43, 99, 100, 4_321, 12_345, 12_347, 19_999];
        let v: Vec<f64> = t
            .iter()
            .map(|&x| {
                if gaps.contains(&(x as usize)) {
                    f64::NAN
                } else {
                    (x * 0.37).sin()
                }
            })
            .collect();
        let runs = finite_runs(&t, &v);
        // The stretches, by index: between consecutive gaps.
        let mut bounds = vec![];
        let mut start = None;
        for (i, y) in v.iter().enumerate() {
            match (y.is_finite(), start) {
                (true, None) => start = Some(i),
                (false, Some(s)) => {
                    bounds.push((s, i - 1));
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(s) = start {
            bounds.push((s, n - 1));
        }
        assert_eq!(runs.len(), bounds.len());
        for (run, (a, b)) in runs.iter().zip(&bounds) {
            assert_eq!(
                run.first().unwrap().0,
                *a as f64,
                "stretch {a}..{b} starts at its first sample"
            );
            assert_eq!(
                run.last().unwrap().0,
                *b as f64,
                "stretch {a}..{b} ends at its last sample"
            );
            assert_eq!(
                run.len() == 1,
                a == b,
                "stretch {a}..{b} has {} points",
                run.len()
            );
            assert!(run.iter().all(|p| p.0 >= *a as f64 && p.0 <= *b as f64));
        }
        let total: usize = runs.iter().map(Vec::len).sum();
        assert!(
            total <= 2 * (4000 + runs.len()),
            "thinned to {total} points"
        );
    }
}
