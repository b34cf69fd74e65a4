//! The plots (MODEL §8–9): each writes a real PNG and an SVG carrying the
//! title and axis titles it was given; bad input is an error, not a panic.

use slidefric_gpu::observe::fit::{amontons_fit, rate_fit};
use slidefric_gpu::output::plot::{
    plot_load, plot_mu_l0, plot_mu_slip, plot_mu_t, plot_mu_t_panels, plot_mu_v,
    plot_mu_v_measures, plot_seed_fits, ErrPoint, Labels, MuDMarks, SeedPanel, Series, AREA_LABEL,
};
use std::path::{Path, PathBuf};

/// Where a test writes its plots: a fresh temporary directory, or, when
/// `SLIDEFRIC_KEEP_PLOTS` names a directory, a subfolder there (to look at).
fn out_dir(name: &str) -> (Option<tempfile::TempDir>, PathBuf) {
    match std::env::var_os("SLIDEFRIC_KEEP_PLOTS") {
        Some(root) => {
            let dir = PathBuf::from(root).join(name);
            std::fs::create_dir_all(&dir).unwrap();
            (None, dir)
        }
        None => {
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path().to_path_buf();
            (Some(tmp), dir)
        }
    }
}

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// Both files exist, the PNG is a real, non-trivial image and the SVG holds
/// every expected string.
fn check_files(stem: &Path, expected: &[&str]) {
    let png_path = stem.with_extension("png");
    let png = std::fs::read(&png_path).unwrap_or_else(|e| panic!("{png_path:?}: {e}"));
    assert_eq!(png[..8], PNG_SIGNATURE, "{png_path:?} is not a PNG");
    assert!(
        png.len() > 8_000,
        "{png_path:?} is only {} bytes",
        png.len()
    );
    let svg_path = stem.with_extension("svg");
    let svg = std::fs::read_to_string(&svg_path).unwrap_or_else(|e| panic!("{svg_path:?}: {e}"));
    assert!(svg.contains("<svg"), "{svg_path:?} is not an SVG");
    for s in expected {
        assert!(svg.contains(s), "{svg_path:?} lacks the text {s:?}");
    }
}

/// Points of µ = 0.3 + 0.012 ln(v/1e-3) with a small wobble and ±0.004 bars.
fn mu_v_points() -> Vec<ErrPoint> {
    (0..7)
        .map(|i| {
            let v = 1e-4 * 10f64.powf(i as f64 / 2.0);
            let y = 0.3 + 0.012 * (v / 1e-3).ln() + 0.003 * (i as f64 * 1.7).sin();
            ErrPoint {
                x: v,
                y,
                lo: y - 0.004,
                hi: y + 0.004,
            }
        })
        .collect()
}

#[test]
fn mu_t_draws_several_series_and_the_collection_marker() {
    let (_tmp, dir) = out_dir("mu_t_draws_several_series_and_the_collection_marker");
    let stem = dir.join("mu_t");
    let t: Vec<f64> = (0..5000).map(|i| i as f64 * 0.01).collect();
    let a: Vec<f64> = t.iter().map(|t| 0.3 + 0.05 * (3.0 * t).sin()).collect();
    let mut b: Vec<f64> = t.iter().map(|t| 0.28 + 0.04 * (2.0 * t).cos()).collect();
    // A non-finite stretch (µ with no normal force) breaks the line only.
    b[1000..1010].fill(f64::NAN);
    let labels = Labels::new("Test run mu(t)", "time t [t0]", "friction mu [-]");
    plot_mu_t(
        &stem,
        &labels,
        &t,
        &[("mu_load", &a), ("mu_normal", &b)],
        Some(10.0),
    )
    .unwrap();
    check_files(
        &stem,
        &[
            "Test run mu(t)",
            "time t [t0]",
            "friction mu [-]",
            "mu_load",
            "mu_normal",
            "data collection from t = 10",
        ],
    );
}

#[test]
fn mu_t_panels_draw_each_definition_smoothed_and_the_mu_d_windows() {
    // Issue 12 item 8: one panel per definition, the running mean over the
    // samples, µ_d's windows and mean ± se marked, one legend per panel.
    let (_tmp, dir) = out_dir("mu_t_panels");
    let stem = dir.join("mu_t");
    let t: Vec<f64> = (0..3000).map(|i| i as f64 * 0.1).collect();
    let noisy = |phase: f64| -> Vec<f64> {
        t.iter()
            .map(|t| 0.1 + 0.3 * (7.0 * t + phase).sin())
            .collect()
    };
    let (a, b, c) = (noisy(0.0), noisy(1.0), noisy(2.0));
    let marks = MuDMarks {
        mean: 0.0917,
        sem: Some(0.0042),
        windows: vec![
            (50.0, 100.0, 0.09),
            (100.0, 150.0, 0.1),
            (150.0, 200.0, 0.085),
        ],
    };
    plot_mu_t_panels(
        &stem,
        &Labels::new("Panels mu(t)", "time t [t0]", "mu [-]"),
        &t,
        &[("panel A", &a), ("panel B", &b), ("panel C", &c)],
        Some(50.0),
        Some(&marks),
        20,
        &[
            (60.0, 80.0, "hold 20".to_string()),
            (120.0, 120.0, "0.1 → 1".to_string()),
        ],
    )
    .unwrap();
    check_files(
        &stem,
        &[
            "Panels mu(t)",
            "time t [t0]",
            "panel A",
            "panel B",
            "panel C",
            "running mean of 20 samples",
            "hold (load point at rest)",
            "hold 20",
            "velocity step (v before → after)",
            "0.1 → 1",
            "0.0917 ± 0.0042 (mean ± se of 3 windows)",
            "µ_d of each window",
            "data collection from t = 50",
        ],
    );
    let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    assert_eq!(
        svg.matches("running mean of 20 samples").count(),
        3,
        "one per panel"
    );
    // Mismatched lengths are an error naming the series.
    let e = plot_mu_t_panels(
        &stem,
        &Labels::MU_T,
        &t,
        &[("short", &a[..10])],
        None,
        None,
        1,
        &[],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("short"), "{e}");
}

/// (x, y) in pixels of each SVG text element whose text is `label`.
fn text_at(svg: &str, label: &str) -> Vec<(f64, f64)> {
    let attr = |tag: &str, name: &str| -> f64 {
        let k = tag.find(&format!(" {name}=\"")).expect(name) + name.len() + 3;
        tag[k..k + tag[k..].find('"').unwrap()].parse().unwrap()
    };
    svg.split("<text ")
        .skip(1)
        .filter(|t| {
            t.split_once('>').is_some_and(|(_, body)| {
                body.trim_start().starts_with(label)
                    && body.trim_start()[label.len()..]
                        .trim_start()
                        .starts_with('<')
            })
        })
        .map(|t| (attr(t, "x"), attr(t, "y")))
        .collect()
}

/// The points of every polyline drawn in `stroke` 1 px wide (the legend's
/// keys are wider), in pixels, each line filled in at every pixel along it
/// (a line through a box need not have a vertex in it).
fn polyline_pixels(svg: &str, stroke: &str) -> Vec<(f64, f64)> {
    svg.split("<polyline ")
        .skip(1)
        .filter(|p| p.contains(&format!("stroke=\"{stroke}\" stroke-width=\"1\"")))
        .flat_map(|p| {
            let k = p.find("points=\"").unwrap() + 8;
            let vertices: Vec<(f64, f64)> = p[k..k + p[k..].find('"').unwrap()]
                .split_whitespace()
                .map(|xy| {
                    let (x, y) = xy.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect();
            let mut out = vertices.first().copied().into_iter().collect::<Vec<_>>();
            for w in vertices.windows(2) {
                let ((x0, y0), (x1, y1)) = (w[0], w[1]);
                let n = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as usize;
                out.extend((1..=n).map(|i| {
                    let f = i as f64 / n as f64;
                    (x0 + f * (x1 - x0), y0 + f * (y1 - y0))
                }));
            }
            out
        })
        .collect()
}

/// Issue 22 item 7: the legends and the protocol's labels stay off the
/// data, even where spikes leave the axis, and the labels of close holds
/// stack instead of overlapping.
#[test]
fn legends_and_hold_labels_stay_off_the_samples() {
    let (_tmp, dir) = out_dir("mu_t_legend_room");
    let stem = dir.join("mu_t");
    let t: Vec<f64> = (0..3000).map(|i| i as f64 * 0.1).collect();
    // A wobble with a spike to 70 every 30 t0 (F_y near 0).
    let mu: Vec<f64> = t
        .iter()
        .enumerate()
        .map(|(i, t)| {
            if i % 300 == 150 {
                70.0
            } else {
                0.1 + 0.3 * (7.0 * t).sin()
            }
        })
        .collect();
    let marks = MuDMarks {
        mean: 0.1,
        sem: Some(0.01),
        windows: vec![(50.0, 150.0, 0.1), (150.0, 250.0, 0.11)],
    };
    let spans = [
        (60.0, 61.0, "hold 1".to_string()),
        (62.0, 65.0, "hold 3".to_string()),
        (200.0, 230.0, "hold 30".to_string()),
    ];
    plot_mu_t_panels(
        &stem,
        &Labels::MU_T,
        &t,
        &[("first", &mu), ("second", &mu)],
        Some(50.0),
        Some(&marks),
        20,
        &spans,
    )
    .unwrap();
    let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    let (h1, h3, h30) = (
        text_at(&svg, "hold 1")[0],
        text_at(&svg, "hold 3")[0],
        text_at(&svg, "hold 30")[0],
    );
    assert!(
        h3.1 < h1.1 - 10.0,
        "hold 3 {h3:?} is not stacked over hold 1 {h1:?}"
    );
    assert_eq!(h30.1, h1.1, "hold 30 has room in the lowest row");
    let samples = polyline_pixels(&svg, "#969696");
    assert!(samples.len() > 10_000, "{} sample pixels", samples.len());
    // The legend boxes: white, 85 % opaque.
    let boxes: Vec<[f64; 4]> = svg
        .split("<rect ")
        .skip(1)
        .filter(|r| r.contains("opacity=\"0.85\" fill=\"#FFFFFF\""))
        .map(|r| {
            let a = |n: &str| -> f64 {
                let k = r.find(&format!("{n}=\"")).unwrap() + n.len() + 2;
                r[k..k + r[k..].find('"').unwrap()].parse().unwrap()
            };
            [a("x"), a("y"), a("width"), a("height")]
        })
        .collect();
    assert_eq!(boxes.len(), 2, "one legend per panel");
    // The labels' boxes: one row (20 px) from the text's top.
    let labels = [h1, h3, h30].map(|(x, y)| [x, y, 60.0, 16.0]);
    for [x, y, w, h] in boxes.iter().copied().chain(labels) {
        let inside = samples
            .iter()
            .filter(|p| p.0 > x + 1.0 && p.0 < x + w - 1.0 && p.1 > y + 1.0 && p.1 < y + h - 1.0)
            .count();
        assert_eq!(
            inside, 0,
            "{inside} sample pixels under the box at ({x}, {y}, {w} × {h})"
        );
    }
}

#[test]
fn mu_v_draws_points_and_the_rate_law_fit() {
    let (_tmp, dir) = out_dir("mu_v_draws_points_and_the_rate_law_fit");
    let stem = dir.join("mu_v");
    let pts = mu_v_points();
    let v: Vec<f64> = pts.iter().map(|p| p.x).collect();
    let mu: Vec<f64> = pts.iter().map(|p| p.y).collect();
    let fit = rate_fit(&v, &mu, None, Some(1e-3)).unwrap();
    let labels = Labels::new("Velocity sweep", "piston velocity v [l0/t0]", "mu_d [-]");
    plot_mu_v(&stem, &labels, &pts, Some(&fit)).unwrap();
    check_files(
        &stem,
        &[
            "Velocity sweep",
            "piston velocity v [l0/t0]",
            "mu_d [-]",
            "a − b = 0.01",
            "\n1e-4\n",
            "\n0.01\n",
        ],
    );
    // Without a fit, and with the default labels (which carry µ).
    let stem = dir.join("mu_v_no_fit");
    plot_mu_v(&stem, &Labels::MU_V, &pts, None).unwrap();
    check_files(&stem, &[Labels::MU_V.title, "v [l0/t0]", "µ [-]"]);
}

/// The sweep's µ(v): the headline µ with its fit, and the other measures
/// as further series, each in the legend with its own marker.
#[test]
fn mu_v_draws_further_measures_beside_the_fitted_one() {
    let (_tmp, dir) = out_dir("mu_v_draws_further_measures_beside_the_fitted_one");
    let stem = dir.join("mu_v");
    let pts = mu_v_points();
    let v: Vec<f64> = pts.iter().map(|p| p.x).collect();
    let mu: Vec<f64> = pts.iter().map(|p| p.y).collect();
    let fit = rate_fit(&v, &mu, None, Some(1e-3)).unwrap();
    let shifted = |dy: f64| -> Vec<ErrPoint> {
        pts.iter()
            .map(|p| ErrPoint {
                y: p.y + dy,
                lo: p.lo + dy,
                hi: p.hi + dy,
                ..*p
            })
            .collect()
    };
    let (load, low) = (shifted(0.01), shifted(-0.15));
    let series = |label, points| Series { label, points };
    plot_mu_v_measures(
        &stem,
        &Labels::MU_V,
        series("headline µ", &pts),
        Some(&fit),
        &[
            series("the load measure", &load),
            series("an empty one", &[]),
            series("half of it", &low),
        ],
    )
    .unwrap();
    check_files(
        &stem,
        &[
            "headline µ",
            "the load measure",
            "half of it",
            "a − b = 0.01",
        ],
    );
    let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    assert!(!svg.contains("an empty one"), "an empty series is left out");
    let bad = [ErrPoint {
        x: 1.0,
        y: f64::NAN,
        lo: 0.0,
        hi: 0.0,
    }];
    let e = plot_mu_v_measures(
        &stem,
        &Labels::MU_V,
        series("headline µ", &pts),
        None,
        &[series("broken", &bad)],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("broken"), "{e}");
}

/// Per-seed fits: one panel per parameter, the rejected seeds apart, the
/// mean ± se in the legend.
#[test]
fn seed_fits_draw_a_panel_per_parameter_with_the_mean_band() {
    let (_tmp, dir) = out_dir("seed_fits_draw_a_panel_per_parameter_with_the_mean_band");
    let stem = dir.join("seed_fits");
    let at = |seed: u64, y: f64, e: f64| ErrPoint {
        x: seed as f64,
        y,
        lo: y - e,
        hi: y + e,
    };
    let panel = |y_label, base: f64| SeedPanel {
        y_label,
        valid: (1..=6)
            .map(|s| at(s, base * (1.0 + 0.1 * (s as f64).sin()), 0.05 * base))
            .collect(),
        rejected: vec![at(7, 3.0 * base, 0.0)],
        mean: Some((base, Some(0.04 * base))),
    };
    let panels = [
        panel("a [-]", 0.01),
        panel("b [-]", 0.008),
        panel("D_c [l0]", 0.5),
        panel("a − b [-]", 0.002),
    ];
    plot_seed_fits(&stem, &Labels::SEED_RATE_STATE, &panels).unwrap();
    check_files(
        &stem,
        &[
            Labels::SEED_RATE_STATE.title,
            "base seed",
            "D_c [l0]",
            "a − b [-]",
            "mean ± se over the 6 valid seeds: 0.5 ± 0.02",
            "fit not valid",
        ],
    );
    // One panel (the healing rate), no rejected seed, one valid seed only.
    let stem = dir.join("healing");
    let one = SeedPanel {
        y_label: Labels::SEED_HEALING.y,
        valid: vec![at(3, 0.02, 0.004)],
        rejected: vec![],
        mean: Some((0.02, None)),
    };
    plot_seed_fits(&stem, &Labels::SEED_HEALING, &[one]).unwrap();
    check_files(
        &stem,
        &[Labels::SEED_HEALING.title, "mean of the 1 valid seed"],
    );
    let e = plot_seed_fits(&stem, &Labels::SEED_HEALING, &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("no panels"), "{e}");
}

#[test]
fn load_draws_friction_and_area_panels_with_fits() {
    let (_tmp, dir) = out_dir("load_draws_friction_and_area_panels_with_fits");
    let stem = dir.join("load");
    let n: Vec<f64> = (1..=6).map(|i| 10.0 * i as f64).collect();
    let f: Vec<f64> = n.iter().map(|n| 0.4 * n + 1.0 + 0.3 * n.sin()).collect();
    let a: Vec<f64> = n
        .iter()
        .map(|n| 0.005 * n + 0.1 + 0.002 * n.cos())
        .collect();
    let fit = amontons_fit(&n, &f, None, Some((&a, None))).unwrap();
    let pts = |y: &[f64], e: f64| -> Vec<ErrPoint> {
        n.iter()
            .zip(y)
            .map(|(&x, &y)| ErrPoint {
                x,
                y,
                lo: y - e,
                hi: y + e,
            })
            .collect()
    };
    let labels = Labels::new("Load sweep", "load N [m0 l0/t0^2]", "force F [m0 l0/t0^2]");
    plot_load(
        &stem,
        &labels,
        "contact fraction A_r",
        &pts(&f, 0.5),
        &pts(&a, 0.003),
        Some(&fit),
    )
    .unwrap();
    check_files(
        &stem,
        &[
            "Load sweep",
            "load N [m0 l0/t0^2]",
            "force F [m0 l0/t0^2]",
            "contact fraction A_r",
            "fit F = µN + F0: µ = 0.399",
        ],
    );
    // Friction only, no area, no fit.
    let stem = dir.join("load_friction_only");
    plot_load(&stem, &Labels::LOAD, AREA_LABEL, &pts(&f, 0.5), &[], None).unwrap();
    check_files(&stem, &[Labels::LOAD.title]);
}

#[test]
fn mu_l0_draws_on_a_log_axis() {
    let (_tmp, dir) = out_dir("mu_l0_draws_on_a_log_axis");
    let stem = dir.join("mu_l0");
    let pts: Vec<ErrPoint> = [4e-3, 2e-3, 1e-3, 5e-4]
        .iter()
        .enumerate()
        .map(|(i, &l0)| {
            let y = 0.35 - 0.01 * i as f64;
            ErrPoint {
                x: l0,
                y,
                lo: y - 0.006,
                hi: y + 0.006,
            }
        })
        .collect();
    let labels = Labels::new("Resolution sweep", "sphere size l0 [m]", "mu_d [-]");
    let l0: Vec<f64> = pts.iter().map(|p| p.x).collect();
    let mu: Vec<f64> = pts.iter().map(|p| p.y).collect();
    let cv = slidefric_gpu::observe::fit::convergence(&l0, &mu).unwrap();
    plot_mu_l0(&stem, &labels, &pts, Some(&cv)).unwrap();
    // Issue 12: the plot states the change between its two finest points.
    let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    assert!(
        svg.contains(&format!(
            "µ changes by {} %",
            slidefric_gpu::output::plot::fmt_num(100.0 * cv.relative_change)
        )),
        "no change stated"
    );
    // The log axis is labelled below its first power of ten too.
    check_files(
        &stem,
        &[
            "Resolution sweep",
            "sphere size l0 [m]",
            "mu_d [-]",
            "\n5e-4\n",
            "\n0.001\n",
            "\n0.002\n",
        ],
    );
}

#[test]
fn degenerate_input_still_draws() {
    let (_tmp, dir) = out_dir("degenerate_input_still_draws");
    let one = [ErrPoint {
        x: 3e-3,
        y: 0.3,
        lo: 0.3,
        hi: 0.3,
    }];
    let stem = dir.join("single_v");
    plot_mu_v(&stem, &Labels::MU_V, &one, None).unwrap();
    check_files(&stem, &[Labels::MU_V.title]);
    let stem = dir.join("single_l0");
    plot_mu_l0(&stem, &Labels::MU_L0, &one, None).unwrap();
    check_files(&stem, &[Labels::MU_L0.title]);
    let stem = dir.join("single_load");
    plot_load(&stem, &Labels::LOAD, AREA_LABEL, &one, &one, None).unwrap();
    check_files(&stem, &[Labels::LOAD.title]);
    // A constant µ(t) of a single sample, with a marker outside the data.
    let stem = dir.join("single_t");
    plot_mu_t(&stem, &Labels::MU_T, &[1.0], &[("mu", &[0.0])], Some(5.0)).unwrap();
    check_files(&stem, &[Labels::MU_T.title]);
    // A dot in the stem is kept, not taken for an extension.
    let stem = dir.join("mu_v_0.1");
    plot_mu_v(&stem, &Labels::MU_V, &one, None).unwrap();
    assert!(dir.join("mu_v_0.1.png").exists());
    assert!(dir.join("mu_v_0.1.svg").exists());
}

#[test]
fn bad_input_is_an_error() {
    let (_tmp, dir) = out_dir("bad_input_is_an_error");
    let stem = dir.join("bad");
    let l = Labels::MU_V;
    let p = |x: f64, y: f64, lo: f64, hi: f64| ErrPoint { x, y, lo, hi };
    let err = plot_mu_v(&stem, &l, &[], None).unwrap_err().to_string();
    assert!(err.contains("no points"), "{err}");
    assert!(plot_mu_l0(&stem, &l, &[], None).is_err());
    assert!(plot_load(&stem, &l, AREA_LABEL, &[], &[], None).is_err());
    assert!(plot_mu_t(&stem, &l, &[], &[], None).is_err());
    assert!(plot_mu_t(&stem, &l, &[1.0, 2.0], &[("mu", &[0.3])], None).is_err());
    assert!(plot_mu_t(&stem, &l, &[1.0], &[("mu", &[f64::NAN])], None).is_err());
    assert!(
        plot_mu_v(&stem, &l, &[p(0.0, 0.3, 0.2, 0.4)], None).is_err(),
        "v = 0"
    );
    assert!(
        plot_mu_l0(&stem, &l, &[p(-1.0, 0.3, 0.2, 0.4)], None).is_err(),
        "l0 < 0"
    );
    assert!(
        plot_mu_v(&stem, &l, &[p(1.0, f64::NAN, 0.2, 0.4)], None).is_err(),
        "NaN"
    );
    assert!(
        plot_mu_v(&stem, &l, &[p(1.0, 0.3, 0.4, 0.2)], None).is_err(),
        "lo > hi"
    );
    // Nothing was written for rejected input.
    assert!(!stem.with_extension("png").exists());
    // A directory that does not exist is an error naming the file.
    let missing = dir.join("no_such_dir").join("x");
    let err = plot_mu_v(&missing, &l, &[p(1.0, 0.3, 0.2, 0.4)], None)
        .unwrap_err()
        .to_string();
    assert!(err.contains("x.png"), "{err}");
}

/// µ against slip across velocity steps (issue 22): each step is a
/// labelled dashed line, in the SVG as its text; a lone point of the fit's
/// curve is not drawn (a model has no samples); bad input is an error.
#[test]
fn velocity_steps_are_marked_and_labelled_on_mu_slip() {
    let (_tmp, dir) = out_dir("mu_slip");
    let stem = dir.join("mu_slip");
    let x: Vec<f64> = (0..40).map(|i| i as f64 * 0.5).collect();
    let mu: Vec<f64> = x.iter().map(|s| 0.3 + 0.01 * (s * 1.3).sin()).collect();
    // The model's curve: a jump at each step drawn upright (two points at
    // one slip), and a lone point between two gaps that must not be drawn.
    let mut fit: Vec<(f64, f64)> = vec![(0.0, 0.3), (8.0, 0.3), (8.0, 0.32), (15.0, 0.31)];
    fit.extend([(15.5, f64::NAN), (16.0, 0.305), (16.5, f64::NAN)]);
    fit.extend([(17.0, 0.3), (19.5, 0.3)]);
    let steps = [(8.0, "0.3 → 1".to_string()), (15.0, "1 → 0.3".to_string())];
    plot_mu_slip(
        &stem,
        &Labels::MU_SLIP,
        &x,
        &[("µ", &mu)],
        Some(("fitted law", &fit)),
        &steps,
    )
    .unwrap();
    check_files(
        &stem,
        &[Labels::MU_SLIP.title, "0.3 → 1", "1 → 0.3", "velocity step"],
    );
    let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    // The lone point at slip 16 would be a circle; the data has none.
    assert!(!svg.contains("<circle"), "a lone point of the fit is drawn");
    assert!(plot_mu_slip(&stem, &Labels::MU_SLIP, &[], &[], None, &[]).is_err());
    let nan = [("µ", &[f64::NAN][..])];
    assert!(plot_mu_slip(&stem, &Labels::MU_SLIP, &[1.0], &nan, None, &[]).is_err());
}
