//! A fuzzed config parser (issue 10): the loader (TOML, `--set` overrides,
//! the schema), the resolver and the sweep expansion fed generated and
//! mutated inputs — random TOML, the shipped configs with one field mutated,
//! extreme numbers, huge arrays and strings, mangled text. Nothing may
//! panic, take more than a second, or allocate more than a bound, and every
//! rejection must name a key, a flag or a line in a message of at most
//! 4 KiB (inputs quoted in it are cut short).
//!
//! Every CI run feeds 10⁴ inputs (seeded, so a failure repeats); for 10⁶:
//!
//!     SLIDEFRIC_FUZZ_CASES=1000000 cargo test --release --test fuzz_config -- --nocapture
//!
//! (SLIDEFRIC_FUZZ_SEED picks another sequence).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use slidefric_gpu::config::{resolve, Config};
use slidefric_gpu::study::sweep::SweepPlan;
use slidefric_gpu::Error;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Counts live heap bytes and their peak, to bound what one input may
/// allocate.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            if new > l.size() {
                let now = LIVE.fetch_add(new - l.size(), Ordering::Relaxed) + new - l.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                LIVE.fetch_sub(l.size() - new, Ordering::Relaxed);
            }
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// What one input may allocate beyond what was live before it.
const ALLOC_BOUND: usize = 256 << 20;
/// How long one input may take.
const TIME_BOUND: Duration = Duration::from_secs(1);

const SHIPPED: &[&str] = &[
    include_str!("../configs/default.toml"),
    include_str!("../configs/sweep-velocity.toml"),
    include_str!("../configs/sweep-load.toml"),
    include_str!("../configs/sweep-load-adhesion.toml"),
    include_str!("../configs/sweep-resolution.toml"),
    include_str!("../configs/bench-batch.toml"),
    include_str!("../configs/sweep-adhesion-velocity.toml"),
    include_str!("../configs/velocity-step.toml"),
    include_str!("../configs/slide-hold-slide.toml"),
    include_str!("../configs/validation/geometric-flat.toml"),
    include_str!("../configs/validation/contact-area-sine.toml"),
];

/// Every key of the schema, and some that are not.
const KEYS: &[&str] = &[
    "units",
    "slider.x",
    "slider.y",
    "slider.offset",
    "material.k1",
    "material.e",
    "material.rho",
    "material.l0",
    "material.t0",
    "material.q",
    "contact.k_sb",
    "contact.k_sb_over_k1",
    "contact.rows",
    "contact.alpha",
    "contact.v_ref",
    "piston.driver",
    "piston.stiffness",
    "piston.stiffness_over_k1",
    "piston.attach_rows",
    "piston.k_p",
    "piston.k_p_over_k1",
    "piston.v",
    "piston.t_a",
    "piston.a_p",
    "piston.velocity_steps.v",
    "piston.velocity_steps.at_distance",
    "piston.velocity_steps.at_time",
    "piston.slide_hold_slide.holds",
    "piston.slide_hold_slide.slide",
    "adhesion.break_length",
    "adhesion.break_force",
    "adhesion.beta",
    "adhesion.tau_c",
    "adhesion.slots",
    "adhesion.ageing_clock",
    "load.g",
    "load.n",
    "load.top_force",
    "base.jitter",
    "base.seed",
    "base.length",
    "base.topography.kind",
    "base.topography.amplitude",
    "base.topography.wavelength",
    "base.topography.rms",
    "base.topography.distribution",
    "base.topography.hurst",
    "base.topography.min_wavelength",
    "base.topography.path",
    "integrator.scheme",
    "integrator.dt",
    "integrator.dt_safety",
    "run.duration",
    "run.distance",
    "run.settle_distance",
    "run.window",
    "run.sample_every",
    "run.sample_interval",
    "run.trajectory_every",
    "sweep.replicas",
    "sweep.param",
    "slider",
    "material",
    "slider.z",
    "piston.velocity",
    "x",
    "",
    ".",
    "a..b",
    "base.topography.kind.x",
];

const WORDS: &[&str] = &[
    "flat",
    "sine",
    "random",
    "self-affine",
    "file",
    "gaussian",
    "uniform",
    "bottom",
    "all",
    "reduced",
    "si",
    "euler-trapezoid",
    "velocity-verlet",
    "/dev/zero",
    "/",
    "/nonexistent.csv",
    "piston.v",
    "load.g",
    "resolution.l0",
    "base.seed",
    "",
    "ß∂ƒ©",
];

fn number(r: &mut ChaCha8Rng) -> String {
    match r.random_range(0..16) {
        0 => "0".into(),
        1 => "-0.0".into(),
        2 => "nan".into(),
        3 => "inf".into(),
        4 => "-inf".into(),
        5 => "1e308".into(),
        6 => "-1e308".into(),
        7 => "5e-324".into(),
        8 => i64::MAX.to_string(),
        9 => i64::MIN.to_string(),
        10 => u32::MAX.to_string(),
        11 => (u32::MAX as u64 + 1).to_string(),
        12 => r.random_range(-10i64..100_000).to_string(),
        13 => format!("{:e}", 10f64.powi(r.random_range(-30..30))),
        14 => format!("{}", r.random::<f64>() * 2.0 - 0.5),
        _ => format!("{}", r.random_range(1..1 << 26)),
    }
}

fn value(r: &mut ChaCha8Rng, depth: u32) -> String {
    match r.random_range(0..if depth > 2 { 4 } else { 8 }) {
        0 | 1 => number(r),
        2 => format!("{:?}", WORDS[r.random_range(0..WORDS.len())]),
        3 => if r.random() { "true" } else { "false" }.into(),
        4 => {
            // Arrays, sometimes huge.
            let n = if r.random_range(0..8) == 0 {
                r.random_range(1000..200_000)
            } else {
                r.random_range(0..5)
            };
            let items: Vec<String> = (0..n).map(|_| number(r)).collect();
            format!("[{}]", items.join(", "))
        }
        5 => {
            let n = r.random_range(0..4);
            let items: Vec<String> = (0..n)
                .map(|_| {
                    let k = ["key", "values", "log", "lin", "from", "to", "points", "x"]
                        [r.random_range(0..8)];
                    format!("{k} = {}", value(r, depth + 1))
                })
                .collect();
            format!("{{ {} }}", items.join(", "))
        }
        6 => format!(
            "{{ from = {}, to = {}, points = {} }}",
            number(r),
            number(r),
            number(r)
        ),
        _ => format!("\"{}\"", "x".repeat(r.random_range(0..100_000))),
    }
}

/// TOML text made of random keys and values.
fn random_toml(r: &mut ChaCha8Rng) -> String {
    let mut s = String::new();
    for _ in 0..r.random_range(0..12) {
        let key = KEYS[r.random_range(0..KEYS.len())];
        match r.random_range(0..4) {
            0 => s += &format!("[{key}]\n"),
            1 => s += &format!("[[{key}]]\n"),
            _ => s += &format!("{key} = {}\n", value(r, 0)),
        }
    }
    s
}

/// A shipped config with one field changed, removed or added.
fn mutated_config(r: &mut ChaCha8Rng) -> (String, Vec<String>) {
    let text = SHIPPED[r.random_range(0..SHIPPED.len())];
    let key = KEYS[r.random_range(0..KEYS.len())];
    match r.random_range(0..3) {
        // Through --set, as a user would.
        0 => (text.to_string(), vec![format!("{key}={}", value(r, 0))]),
        // A line of the text replaced.
        1 => {
            let lines: Vec<&str> = text.lines().collect();
            let k = r.random_range(0..lines.len());
            let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            if let Some((lhs, _)) = lines[k].split_once('=') {
                out[k] = format!("{lhs}= {}", value(r, 0));
            } else {
                out.remove(k);
            }
            (out.join("\n"), vec![])
        }
        // Several overrides at once.
        _ => {
            let sets = (0..r.random_range(1..5))
                .map(|_| format!("{}={}", KEYS[r.random_range(0..KEYS.len())], value(r, 1)))
                .collect();
            (text.to_string(), sets)
        }
    }
}

/// A shipped config with its bytes mangled.
fn mangled_text(r: &mut ChaCha8Rng) -> String {
    let mut b = SHIPPED[r.random_range(0..SHIPPED.len())]
        .as_bytes()
        .to_vec();
    for _ in 0..r.random_range(1..8) {
        if b.is_empty() {
            break;
        }
        let i = r.random_range(0..b.len());
        match r.random_range(0..4) {
            0 => b[i] = r.random(),
            1 => {
                b.remove(i);
            }
            2 => b.insert(i, b"=[]{}\"'#\n.,-0123456789eE"[r.random_range(0..24)]),
            _ => b.truncate(i),
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

/// Whether an error names a key, a flag or a line, as a user needs.
fn names_a_key_or_line(e: &Error) -> bool {
    match e {
        Error::Config { key, .. } => !key.is_empty(),
        Error::Override { assignment, .. } => !assignment.is_empty(),
        Error::Parse { message, .. } => {
            message.contains("line ")
                || message.contains("in `")
                || message.contains("missing field `")
                || message.contains("unknown field `")
                || message.contains("not a config")
        }
        Error::Io { path, .. } => !path.as_os_str().is_empty(),
        _ => false,
    }
}

/// Loads, resolves and (for a sweep) expands one input.
fn feed(text: &str, sets: &[String]) -> Result<(), Error> {
    let cfg = Config::from_text_with_overrides(text, "fuzz", sets)?;
    if cfg.sweep.is_some() {
        SweepPlan::from_text(text, "fuzz", sets, None).map(|_| ())
    } else {
        resolve(&cfg, None).map(|_| ())
    }
}

#[test]
fn the_config_loader_survives_generated_and_mutated_input() {
    let cases: u64 = std::env::var("SLIDEFRIC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000);
    let seed: u64 = std::env::var("SLIDEFRIC_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20261215);
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    // Quiet the default hook: panics are caught and reported below.
    std::panic::set_hook(Box::new(|_| {}));
    let (mut ok, mut refused) = (0u64, 0u64);
    let mut slowest = Duration::ZERO;
    let mut largest = 0usize;
    for i in 0..cases {
        let (text, sets) = match r.random_range(0..4) {
            0 => (random_toml(&mut r), vec![]),
            1 => (mangled_text(&mut r), vec![]),
            _ => mutated_config(&mut r),
        };
        let before = LIVE.load(Ordering::Relaxed);
        PEAK.store(before, Ordering::Relaxed);
        let start = Instant::now();
        let got = std::panic::catch_unwind(|| feed(&text, &sets));
        let took = start.elapsed();
        let grew = PEAK.load(Ordering::Relaxed).saturating_sub(before);
        let show = || {
            let t: String = text.chars().take(600).collect();
            format!("case {i} (seed {seed}):\n--- text ---\n{t}\n--- sets --- {sets:?}")
        };
        // The default hook back before failing, so the failure is printed.
        let fail = |why: String| -> ! {
            let _ = std::panic::take_hook();
            panic!("{why} on {}", show())
        };
        match got {
            Err(_) => fail("panicked".into()),
            Ok(Ok(())) => ok += 1,
            Ok(Err(e)) if e.to_string().len() > 4096 => {
                fail(format!("a message of {} bytes", e.to_string().len()))
            }
            Ok(Err(e)) if names_a_key_or_line(&e) => refused += 1,
            Ok(Err(e)) => fail(format!("the rejection names no key or line: {e}\n")),
        }
        if took >= TIME_BOUND {
            fail(format!("took {took:?}"));
        }
        if grew >= ALLOC_BOUND {
            fail(format!("allocated {grew} bytes"));
        }
        slowest = slowest.max(took);
        largest = largest.max(grew);
    }
    let _ = std::panic::take_hook();
    println!(
        "{cases} inputs: {ok} accepted, {refused} refused; slowest {slowest:?}, most allocated {} KiB",
        largest / 1024
    );
    // The generators must reach both outcomes, or they test nothing.
    assert!(
        ok > cases / 50 && refused > cases / 2,
        "{ok} accepted, {refused} refused"
    );
}
