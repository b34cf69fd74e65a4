//! Helpers shared by the integration tests.
#![allow(dead_code)]

use slidefric_gpu::config::{resolve, Config, Params};
use slidefric_gpu::cpu::CpuStepper;
use slidefric_gpu::model::ParticleState;
use slidefric_gpu::stepper::{Observation, Snapshot};
use slidefric_gpu::{Result, Stepper, System};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Resolves a config given as TOML text.
pub fn params(toml: &str) -> Params {
    let cfg = Config::from_toml_str(toml, "test").expect("test config parses");
    resolve(&cfg, None).expect("test config resolves")
}

/// The resolve error of a config given as TOML text plus overrides.
pub fn error_of(toml: &str, sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match Config::from_text_with_overrides(toml, "test", &sets).and_then(|c| resolve(&c, None)) {
        Ok(_) => panic!("expected an error for {sets:?}"),
        Err(e) => e.to_string(),
    }
}

/// A small valid base config; tests override what they need.
pub const SMALL: &str = r#"
[slider]
x = 16
y = 4
[material]
k1 = 1000.0
q = 0.1
[piston]
v = 0.2
t_a = 5.0
[run]
distance = 6.0
window = 1.0
"#;

/// A sweep of six tiny runs (three velocities, two replicas), each a
/// fraction of a second.
pub const TINY_SWEEP: &str = r#"
[slider]
x = 8
y = 2
[material]
k1 = 500.0
q = 0.2
[piston]
t_a = 2.0
[base]
seed = 11
[run]
distance = 3.0
settle_distance = 0.2
window = 0.5
[sweep]
replicas = 2
[[sweep.param]]
key = "piston.v"
log = { from = 0.05, to = 0.5, points = 3 }
"#;

/// The binary, run from the project folder, without Mesa's device-select
/// layer or backtraces.
pub fn bin() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_slidefric-gpu"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NODEVICE_SELECT", "1")
        .env("RUST_BACKTRACE", "0");
    c
}

/// Overrides that make the default config a run of a few tenths of a
/// second: 3 l0 of sliding, measured from t_a = 2.
pub const QUICK_SETS: &[&str] = &[
    "--set",
    "run.distance=3",
    "--set",
    "piston.t_a=2",
    "--set",
    "run.settle_distance=0",
    "--set",
    "run.window=0.5",
];

/// An f64 stepper at a given state of a system built from params.
pub fn stepper(p: Params, state: Option<Vec<ParticleState>>) -> (System, CpuStepper<f64>) {
    let sys = System::new(p).expect("system builds");
    let st = state.unwrap_or_else(|| sys.initial_state());
    let s = CpuStepper::<f64>::new(&sys, &st);
    (sys, s)
}

/// runs.csv without its last column (wall time, which differs between two
/// executions of the same runs), and sweep.json.
pub fn sweep_results(out: &std::path::Path) -> (String, String) {
    let csv = std::fs::read_to_string(out.join("runs.csv")).expect("runs.csv");
    let csv: String = csv
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string() + "\n")
        .collect();
    (
        csv,
        std::fs::read_to_string(out.join("sweep.json")).expect("sweep.json"),
    )
}

/// Every file and folder under `dir` with its size and modification time:
/// equal snapshots mean nothing was written there.
pub fn snapshot(dir: &std::path::Path) -> Vec<(std::path::PathBuf, u64, std::time::SystemTime)> {
    let mut out = vec![];
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let m = e.metadata().unwrap();
            if m.is_dir() {
                stack.push(e.path());
            }
            out.push((e.path(), m.len(), m.modified().unwrap()));
        }
    }
    out.sort();
    out
}

/// The initial lattice of `sys`, pushed into the base, shaken and moving:
/// a state that exercises every force term from the first step.
#[allow(dead_code)]
pub fn perturbed(sys: &System) -> Vec<ParticleState> {
    let mut st = sys.initial_state();
    for (i, s) in st.iter_mut().enumerate() {
        let a = i as f64;
        s[0] += 0.03 * (a * 0.7).sin();
        s[1] -= 0.05 + 0.02 * (a * 1.3).cos();
        s[2] = 0.2 * (a * 0.3).sin();
        s[3] = 0.2 * (a * 0.9).cos();
    }
    st
}

/// A stepper that raises the interrupt flag at its `stop_at`-th
/// observation, as Ctrl-C would between batches, or at its
/// `stop_at_advance`-th advance, as Ctrl-C would inside one; fails its
/// `fail_at`-th observation, and fails its snapshots with `snap_fails`.
pub struct Hooked {
    pub inner: Box<dyn Stepper>,
    pub flag: Arc<AtomicBool>,
    pub stop_at: usize,
    pub stop_at_advance: usize,
    pub fail_at: usize,
    pub snap_fails: bool,
}

/// `inner` with no hook set.
pub fn hooked(inner: Box<dyn Stepper>) -> Hooked {
    Hooked {
        inner,
        flag: Arc::new(AtomicBool::new(false)),
        stop_at: usize::MAX,
        stop_at_advance: usize::MAX,
        fail_at: usize::MAX,
        snap_fails: false,
    }
}

impl Stepper for Hooked {
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn identity(&self) -> String {
        self.inner.identity()
    }
    fn advance(&mut self, walls: &[f64], sample: bool) -> Result<()> {
        self.stop_at_advance = self.stop_at_advance.saturating_sub(1);
        if self.stop_at_advance == 0 {
            self.flag.store(true, Ordering::Relaxed);
        }
        self.inner.advance(walls, sample)
    }
    fn sync(&mut self) -> Result<()> {
        self.inner.sync()
    }
    fn observe(&mut self, with_sample: bool) -> Result<Observation> {
        self.stop_at = self.stop_at.saturating_sub(1);
        if self.stop_at == 0 {
            self.flag.store(true, Ordering::Relaxed);
        }
        self.fail_at = self.fail_at.saturating_sub(1);
        if self.fail_at == 0 {
            return Err(slidefric_gpu::Error::Gpu("device lost (a test)".into()));
        }
        self.inner.observe(with_sample)
    }
    fn read_state(&mut self) -> Result<Vec<ParticleState>> {
        self.inner.read_state()
    }
    fn rebase(&mut self, shift: i64) -> Result<()> {
        self.inner.rebase(shift)
    }
    fn frame(&self) -> i64 {
        self.inner.frame()
    }
    fn f64_state(&self) -> bool {
        self.inner.f64_state()
    }
    fn snapshot(&mut self) -> Result<Snapshot> {
        if self.snap_fails {
            return Err(slidefric_gpu::Error::Gpu("no room (a test)".into()));
        }
        self.inner.snapshot()
    }
    fn restore(&mut self, s: &Snapshot, steps: u64) -> Result<()> {
        self.inner.restore(s, steps)
    }
}

/// summary.json without its wall times.
pub fn summary(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v.as_object_mut().unwrap().remove("timing");
    v
}

pub fn cpu64(sys: &System, st: &[ParticleState]) -> Box<dyn Stepper> {
    Box::new(CpuStepper::<f64>::new(sys, st))
}

pub fn cpu32(sys: &System, st: &[ParticleState]) -> Box<dyn Stepper> {
    Box::new(CpuStepper::<f32>::new(sys, st))
}

/// cpu-fast on `threads` threads, as a stepper maker.
pub fn fast(threads: usize) -> impl Fn(&System, &[ParticleState]) -> Box<dyn Stepper> {
    move |sys, st| {
        let o = slidefric_gpu::fast::FastOptions {
            threads: Some(threads),
            level: None,
        };
        Box::new(slidefric_gpu::fast::FastStepper::new(sys, st, o).unwrap())
    }
}

/// Sends `sig` (e.g. "-INT") to `child` with kill(1).
pub fn signal(child: &std::process::Child, sig: &str) {
    let st = std::process::Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

/// The high-water mark of process `pid`'s resident memory [KiB] (VmHWM).
pub fn vm_hwm_kib(pid: u32) -> Option<u64> {
    slidefric_gpu::study::estimate::proc_kib(&format!("/proc/{pid}/status"), "VmHWM:")
}

/// Writes `toml` as c.toml into a fresh folder and runs `slidefric-gpu
/// <command> --backend cpu -q --out <folder>/<out> c.toml`, which must
/// succeed (its stderr is the message if not). Returns the folder.
pub fn cli_in_fresh_dir(command: &str, toml: &str, out: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("c.toml");
    std::fs::write(&cfg, toml).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_slidefric-gpu"))
        .args([command, "--backend", "cpu", "-q", "--out"])
        .arg(dir.path().join(out))
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir
}
