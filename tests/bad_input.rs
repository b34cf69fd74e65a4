//! The catalogue of bad input (issue 10): every kind of nonsense a user
//! can give the command line, each refused before anything runs, with one
//! clear message naming the key (or flag, file and line), the value and the
//! fix, an exit status of 1 (2 for what clap itself refuses), no panic and
//! no backtrace even under RUST_BACKTRACE=1, and nothing written or changed
//! in the folder the command ran in. README.md states how many kinds this
//! file covers; `readme_states_the_count` keeps the two equal.

use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_slidefric-gpu");
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

mod common;

use common::{snapshot, TINY_SWEEP};

/// A small run config.
const SMALL: &str = r#"
[slider]
x = 8
y = 2
[material]
k1 = 500.0
[piston]
t_a = 2.0
[run]
distance = 2.5
settle_distance = 0.2
window = 0.5
"#;

struct Case {
    /// What kind of bad input this is.
    what: &'static str,
    /// Arguments; `{root}` is the project folder, `{dir}` the case's folder.
    args: &'static [&'static str],
    /// Files (name, text) written into the case's folder first.
    files: &'static [(&'static str, &'static str)],
    /// Commands run first to set up the folder (arguments as above,
    /// separated by spaces).
    setup: &'static [&'static str],
    /// Files (name, bytes) written into the case's folder after the setup,
    /// as a damaged file would be.
    damage: &'static [(&'static str, &'static [u8])],
    /// Whether the setup first leaves a killed run in `{dir}/k` (see
    /// [`KILLED`]).
    killed: bool,
    /// Exit status.
    code: i32,
    /// What stderr must say.
    says: &'static [&'static str],
}

const fn case(
    what: &'static str,
    args: &'static [&'static str],
    says: &'static [&'static str],
) -> Case {
    Case {
        what,
        args,
        files: &[],
        setup: &[],
        damage: &[],
        killed: false,
        code: 1,
        says,
    }
}

const DEFAULT: &str = "{root}/configs/default.toml";

const CASES: &[Case] = &[
    // Config values, through `check` and `run`.
    case("zero columns", &["check", DEFAULT, "--set", "slider.x=0"], &["slider.x", "0", "at least one column"]),
    case("negative count", &["check", DEFAULT, "--set", "slider.y=-3"], &["--set slider.y=-3", "slider.y", "u32"]),
    case("fractional count", &["check", DEFAULT, "--set", "slider.x=1.5"], &["--set slider.x=1.5", "slider.x", "expected u32"]),
    case("slider too large for indices", &["check", DEFAULT, "--set", "slider.x=33554432", "--set", "slider.y=2"], &["slider.x × slider.y", "2^24"]),
    case("slider too large for memory", &["run", DEFAULT, "--backend", "cpu", "--set", "slider.x=16384", "--set", "slider.y=16384"], &["slider.x × slider.y", "16384 × 16384", "GiB", "available"]),
    case("negative stiffness", &["check", DEFAULT, "--set", "material.k1=-5"], &["material.k1", "-5", "positive"]),
    case("stiffness as a word", &["check", DEFAULT, "--set", "material.k1=abc"], &["--set material.k1=abc", "material.k1", "f64"]),
    case("damping out of range", &["check", DEFAULT, "--set", "material.q=-0.1"], &["material.q", "-0.1", "[0, 10]"]),
    case("damping not a number", &["check", DEFAULT, "--set", "material.q=nan"], &["material.q", "NaN"]),
    case("SI value in reduced units", &["check", DEFAULT, "--set", "material.e=1e7"], &["material.e", "units = \"si\""]),
    case("unknown unit system", &["check", DEFAULT, "--set", "units=imperial"], &["--set units=imperial", "reduced", "si"]),
    case("SI config missing t0", &["check", "{dir}/si.toml"], &["material.t0", "missing"]),
    case("both junction stiffnesses", &["check", DEFAULT, "--set", "contact.k_sb=100"], &["contact.k_sb", "exactly one"]),
    case("unknown contact rows", &["check", DEFAULT, "--set", "contact.rows=top"], &["--set contact.rows=top", "bottom", "all"]),
    case("piston standing still", &["check", DEFAULT, "--set", "piston.v=0"], &["piston.v", "forward"]),
    case("infinite stiffness", &["check", DEFAULT, "--set", "material.k1=inf"], &["material.k1 = inf", "finite", "(allowed: (0, ∞))"]),
    case("infinite piston velocity", &["check", DEFAULT, "--set", "piston.v=inf"], &["piston.v", "finite"]),
    case("negative acceleration time", &["check", DEFAULT, "--set", "piston.t_a=-1"], &["piston.t_a", "-1"]),
    case("acceleration time and acceleration", &["check", DEFAULT, "--set", "piston.a_p=0.1"], &["piston.t_a / piston.a_p", "exactly one"]),
    case("gravity pointing up", &["check", DEFAULT, "--set", "load.g=1"], &["load.g = 1:", "down", "(−∞, 0]"]),
    case("no load at all", &["check", DEFAULT, "--set", "load.g=0"], &["load.g", "normal load"]),
    case("normal load pulling up", &["check", DEFAULT, "--set", "load.g=0", "--set", "load.top_force=-3"], &["load.top_force", "-3"]),
    case("jitter that swaps spheres", &["check", DEFAULT, "--set", "base.jitter=0.5"], &["base.jitter", "0.5", "[0, 0.5)"]),
    case("base too short", &["check", DEFAULT, "--set", "base.length=20"], &["base.length", "20", "travels"]),
    case("sine of zero wavelength", &["check", DEFAULT, "--set", "base.topography.kind=sine", "--set", "base.topography.amplitude=0.3", "--set", "base.topography.wavelength=0"], &["base.topography.wavelength", "0"]),
    case("Hurst exponent above 1", &["check", DEFAULT, "--set", "base.topography.kind=self-affine", "--set", "base.topography.rms=0.3", "--set", "base.topography.hurst=1.5"], &["base.topography.hurst", "1.5", "(0, 1)"]),
    case("negative rms", &["check", DEFAULT, "--set", "base.topography.kind=random", "--set", "base.topography.rms=-1"], &["base.topography.rms", "-1"]),
    case("topography key of another kind", &["check", DEFAULT, "--set", "base.topography.amplitude=0.3"], &["--set base.topography.amplitude=0.3", "amplitude"]),
    case("height file missing", &["check", DEFAULT, "--set", "base.topography.kind=file", "--set", "base.topography.path=/nonexistent/h.csv"], &["/nonexistent/h.csv", "No such file"]),
    case("height file of x, z columns", &["check", "{dir}/xz.toml"], &["base.topography.path", "xz.csv:2", "2 columns"]),
    case("height file with a word", &["check", "{dir}/word.toml"], &["base.topography.path", "word.csv:3", "'high' is not a height"]),
    case("height file of heights on one line", &["check", "{dir}/row.toml"], &["base.topography.path", "row.csv:1", "'0.1 0.2 0.3' has 3 values", "a line of its own"]),
    case("height file too short", &["check", "{dir}/short.toml"], &["base.topography.path", "heights"]),
    case("unstable time step", &["check", DEFAULT, "--set", "integrator.dt=0.5"], &["integrator.dt", "0.5", "needs dt <"]),
    case("negative time step", &["check", DEFAULT, "--set", "integrator.dt=-0.001"], &["integrator.dt", "positive"]),
    case("safety factor above 1", &["check", DEFAULT, "--set", "integrator.dt_safety=1.5"], &["integrator.dt_safety", "1.5"]),
    case("unknown scheme", &["check", DEFAULT, "--set", "integrator.scheme=rk4"], &["--set integrator.scheme=rk4", "euler-trapezoid"]),
    case("zero window", &["check", DEFAULT, "--set", "run.window=0"], &["run.window", "positive"]),
    case("sample every 0 steps", &["check", DEFAULT, "--set", "run.sample_every=0"], &["run.sample_every", "0"]),
    case("sample interval below dt", &["check", DEFAULT, "--set", "run.sample_interval=1e-9"], &["run.sample_interval", "at least one step"]),
    case("sample interval beyond 2^32 steps", &["check", DEFAULT, "--set", "run.sample_interval=1e12"], &["run.sample_interval", "2^32"]),
    case("collection after the run", &["check", DEFAULT, "--set", "run.settle_distance=100"], &["run.distance", "data collection starts"]),
    case("adhesion run beyond the junction clock", &["check", DEFAULT, "--set", "adhesion.break_length=0.01", "--set", "run.distance=1e8"], &["run.distance", "2^32", "shorten the run"]),
    case("velocity steps placed twice", &["check", DEFAULT, "--set", "piston.velocity_steps.v=[0.5]", "--set", "piston.velocity_steps.at_distance=[5]", "--set", "piston.velocity_steps.at_time=[60]"], &["piston.velocity_steps.at_distance / piston.velocity_steps.at_time", "remove one"]),
    case("velocity steps unplaced", &["check", DEFAULT, "--set", "piston.velocity_steps.v=[0.5]"], &["piston.velocity_steps.at_distance", "(missing)", "at_time"]),
    case("velocity step to a stop", &["check", DEFAULT, "--set", "piston.velocity_steps.v=[0.0]", "--set", "piston.velocity_steps.at_distance=[5]"], &["piston.velocity_steps.v[0]", "= 0", "slide_hold_slide"]),
    case("velocity steps out of order", &["check", DEFAULT, "--set", "piston.velocity_steps.v=[0.5,0.1]", "--set", "piston.velocity_steps.at_distance=[9,5]"], &["piston.velocity_steps.at_distance[1]", "= 5", "increasing"]),
    case("velocity step during the ramp", &["check", DEFAULT, "--set", "piston.velocity_steps.v=[0.5]", "--set", "piston.velocity_steps.at_distance=[0.5]"], &["piston.velocity_steps.at_distance[0]", "0.5", "after the ramp"]),
    case("velocity steps without their places", &["check", DEFAULT, "--set", "piston.velocity_steps.v=[0.5,0.1]", "--set", "piston.velocity_steps.at_distance=[5]"], &["piston.velocity_steps.at_distance", "1 values", "2 values"]),
    case("two protocols", &["check", DEFAULT, "--set", "piston.velocity_steps.v=[0.5]", "--set", "piston.velocity_steps.at_distance=[5]", "--set", "piston.slide_hold_slide.holds=[1]"], &["piston.velocity_steps / piston.slide_hold_slide", "one piston schedule"]),
    case("run shorter than its protocol", &["check", DEFAULT, "--set", "piston.velocity_steps.v=[0.5]", "--set", "piston.velocity_steps.at_distance=[50]"], &["run.distance", "= 40", "last velocity step", "leave run.distance and run.duration out"]),
    case("negative hold", &["check", DEFAULT, "--set", "piston.slide_hold_slide.holds=[-1]"], &["piston.slide_hold_slide.holds[0]", "-1", "positive time"]),
    case("no holds", &["check", DEFAULT, "--set", "piston.slide_hold_slide.holds=[]"], &["piston.slide_hold_slide.holds", "[]", "one value or more"]),
    case("duration and distance", &["check", DEFAULT, "--set", "run.duration=10"], &["run.duration / run.distance", "exactly one"]),
    case("unknown key", &["run", DEFAULT, "--backend", "cpu", "--set", "slider.wheels=4"], &["--set slider.wheels=4", "unknown field `wheels`"]),
    case("unknown table in the file", &["check", "{dir}/pistons.toml"], &["pistons.toml", "unknown field `pistons`"]),
    case("override without =", &["check", DEFAULT, "--set", "piston.v"], &["--set piston.v: missing '='", "expected KEY=VALUE, e.g. --set piston.v=0.1"]),
    case("override without a key", &["check", DEFAULT, "--set", "=3"], &["--set =3:", "no key", "expected KEY=VALUE"]),
    case("override without a value", &["check", DEFAULT, "--set", "piston.v="], &["--set piston.v=:", "no value after '='", "expected KEY=VALUE, e.g. --set piston.v=0.1"]),
    case("override into a value", &["check", DEFAULT, "--set", "slider.x.y=3"], &["--set slider.x.y=3", "'x' is a value"]),
    case("config file missing", &["run", "{dir}/nope.toml", "--backend", "cpu"], &["nope.toml", "not found"]),
    case("config that is a device", &["check", "/dev/zero"], &["/dev/zero", "not a regular file"]),
    case("config that is a folder", &["run", "{dir}", "--backend", "cpu"], &["not a regular file"]),
    case("height file that is a device", &["check", DEFAULT, "--set", "base.topography.kind=file", "--set", "base.topography.path=/dev/zero"], &["base.topography.path", "/dev/zero", "not a regular file"]),
    case("TOML syntax error", &["check", "{dir}/broken.toml"], &["broken.toml", "line 3"]),
    // Flags.
    case("an adapter for the CPU", &["run", DEFAULT, "--backend", "cpu", "--adapter", "llvmpipe"], &["--adapter", "CPU backend has no adapters"]),
    case("f64 on a GPU backend", &["run", DEFAULT, "--backend", "vulkan", "--precision", "f64"], &["--precision f64", "GPU path is f32", "--backend cpu"]),
    case("f64 with auto", &["run", DEFAULT, "--precision", "f64"], &["--precision f64", "--backend cpu"]),
    case("Metal on Linux", &["run", DEFAULT, "--backend", "metal"], &["no Metal GPU adapter", "only on macOS", "--backend vulkan"]),
    case("DX12 on Linux", &["run", DEFAULT, "--backend", "dx12"], &["no DX12 GPU adapter", "only on Windows"]),
    Case { code: 2, ..case("unknown backend", &["run", DEFAULT, "--backend", "cuda"], &["invalid value 'cuda'", "--backend"]) },
    case("adapter that does not exist", &["run", DEFAULT, "--adapter", "no-such-gpu"], &["--adapter \"no-such-gpu\"", "adapters"]),
    case("output folder that cannot be made", &["run", DEFAULT, "--backend", "cpu", "--out", "/proc/slidefric"], &["/proc/slidefric: cannot create the folder there", "/proc is a proc file system", "choose an --out on a disk"]),
    case("output folder below a file", &["run", DEFAULT, "--backend", "cpu", "--out", "{dir}/si.toml/r"], &["{dir}/si.toml/r: cannot create the folder there", "{dir}/si.toml is a file, not a folder", "another --out"]),
    case("output folder that is a file", &["run", DEFAULT, "--backend", "cpu", "--out", "{dir}/si.toml"], &["si.toml", "is a file"]),
    case("shard 0", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--shard", "0/2"], &["--shard", "0/2", "1 ≤ K ≤ N"]),
    case("shard beyond the count", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--shard", "3/2"], &["--shard", "3/2"]),
    case("shard not K/N", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--shard", "half"], &["--shard \"half\"", "K/N"]),
    case("zero threads", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--threads", "0"], &["--threads 0"]),
    case("no-batch on the CPU", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--no-batch"], &["--no-batch", "GPU sweeps"]),
    case("f32 sweep on the CPU", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--precision", "f32"], &["--precision f32", "f64 reference"]),
    case("adapter for cpu-fast", &["run", DEFAULT, "--backend", "cpu-fast", "--adapter", "llvmpipe"], &["--adapter", "cpu-fast backend has no adapters"]),
    case("f64 on cpu-fast", &["run", DEFAULT, "--backend", "cpu-fast", "--precision", "f64"], &["--precision f64", "cpu-fast", "is f32", "--backend cpu"]),
    case("adhesion on cpu-fast", &["run", DEFAULT, "--backend", "cpu-fast", "--set", "adhesion.break_length=0.01"], &["adhesion", "cpu-fast", "--backend cpu"]),
    case("threads for the reference", &["run", DEFAULT, "--backend", "cpu", "--threads", "2"], &["--threads 2", "--backend cpu-fast"]),
    case("more threads than rows", &["run", DEFAULT, "--backend", "cpu-fast", "--threads", "9"], &["--threads", "9", "1 to 8", "slider.y"]),
    case("zero threads for a run", &["run", DEFAULT, "--backend", "cpu-fast", "--threads", "0"], &["--threads 0", "at least 1"]),
    case("bench strip of 0 columns", &["bench", "--backend", "cpu", "--strip", "0"], &["--strip 0", "at least 1"]),
    case("bench strip of 5 rows", &["bench", "--backend", "cpu", "--rows", "5"], &["--rows 5", "1 to 4"]),
    case("bench size not XxY", &["bench", "--backend", "cpu", "--sizes", "12"], &["--sizes", "\"12\"", "XxY"]),
    case("bench for no time", &["bench", "--backend", "cpu", "--seconds", "0"], &["--seconds", "> 0"]),
    case("plot of a folder with no results", &["plot", "{dir}"], &["neither a run folder", "sweep folder"]),
    // Sweeps.
    case("a run config given to sweep", &["sweep", DEFAULT, "--backend", "cpu"], &["sweep", "no sweep", "slidefric-gpu run"]),
    case("unknown swept key", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.param=[{key = \"piston.vv\", values = [0.1]}]"], &["sweep.param.key", "piston.vv", "unknown field"]),
    case("swept seed", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.param=[{key = \"base.seed\", values = [1, 2]}]"], &["sweep.param.key", "base.seed", "replicas"]),
    case("a key swept twice", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.param=[{key = \"piston.v\", values = [0.1]}, {key = \"piston.v\", values = [0.2]}]"], &["sweep.param.key", "twice"]),
    case("log range through zero", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.param=[{key = \"piston.v\", log = {from = 0.0, to = 1.0, points = 3}}]"], &["sweep.param[piston.v].log", "> 0"]),
    case("range of no points", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.param=[{key = \"piston.v\", lin = {from = 0.1, to = 1.0, points = 0}}]"], &["sweep.param[piston.v].points", "0"]),
    case("values and a range", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.param=[{key = \"piston.v\", values = [0.1], lin = {from = 0.1, to = 1.0, points = 2}}]"], &["sweep.param[piston.v]", "exactly one of values, log, lin"]),
    case("nothing swept", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.param=[]", "--set", "sweep.replicas=1"], &["sweep.param", "nothing to sweep", "sweep.replicas ≥ 2"]),
    case("zero replicas", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.replicas=0"], &["sweep.replicas", "0"]),
    case("a sweep too large", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.param=[{key = \"piston.v\", lin = {from = 0.1, to = 1.0, points = 10001}}]"], &["points", "10000"]),
    case("a product of sweeps too large", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.replicas=200", "--set", "sweep.param=[{key = \"piston.v\", lin = {from = 0.1, to = 1.0, points = 100}}]"], &["sweep", "20000 runs", "at most 10000"]),
    case("resolution sweep in reduced units", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "sweep.param=[{key = \"resolution.l0\", values = [0.001]}]"], &["sweep.param.key", "resolution.l0", "units = \"si\""]),
    case("resolution sweep without l0", &["sweep", "{dir}/resolution.toml", "--backend", "cpu"], &["material.l0", "missing", "resolution.l0"]),
    case("a resolution at which the slider vanishes", &["sweep", "{dir}/resolution.toml", "--backend", "cpu", "--set", "material.l0=0.001", "--set", "sweep.param=[{key = \"resolution.l0\", values = [1.0]}]"], &["resolution.l0", "slider.x = 8", "0.008 spheres at this l0"]),
    case("a sweep too large for memory", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--threads", "2", "--set", "slider.x=16384", "--set", "slider.y=16384"], &["slider.x × slider.y", "2 runs at a time", "GiB", "fewer --threads"]),
    case("a sweep of which no run resolves", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--set", "integrator.dt=5.0"], &["no run of this sweep resolves", "integrator.dt"]),
    // Folders that hold results.
    Case { setup: &["run {dir}/small.toml --backend cpu -q --out {dir}/r"], ..case("run into a folder that holds a run", &["run", "{dir}/small.toml", "--backend", "cpu", "--out", "{dir}/r"], &["{dir}/r", "already holds", "--overwrite"]) },
    case("--overwrite on a folder of other files", &["run", "{dir}/small.toml", "--backend", "cpu", "--out", "{dir}", "--overwrite"], &["does not write", "broken.toml", "another --out"]),
    Case { setup: &["sweep {dir}/sweep.toml --backend cpu -q --out {dir}/s"], ..case("sweep into a folder that holds a sweep", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--out", "{dir}/s"], &["already holds a sweep", "--resume", "--overwrite"]) },
    case("sweep into a folder of other files", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--out", "{dir}"], &["does not write", "another --out"]),
    Case { setup: &["sweep {dir}/sweep.toml --backend cpu -q --out {dir}/s"], ..case("resume after a config change", &["sweep", "{dir}/sweep.toml", "--backend", "cpu", "--out", "{dir}/s", "--resume", "--set", "material.q=0.3"], &["--resume", "runs/run_0000 ran another config", "material.q: 0.2 → 0.3", "--overwrite"]) },
    Case { code: 2, ..case("resume and overwrite at once", &["sweep", "{dir}/sweep.toml", "--resume", "--overwrite"], &["--resume", "--overwrite", "cannot be used with"]) },
    // Checkpoints (tests/checkpoint.rs refuses a changed config, another
    // backend and a cut file, which need a killed run).
    case("negative checkpoint interval", &["run", "{dir}/small.toml", "--backend", "cpu", "--out", "{dir}/r", "--checkpoint-every", "-1"], &["--checkpoint-every -1", "≥ 0"]),
    case("resume of a folder that does not exist", &["run", "{dir}/small.toml", "--backend", "cpu", "--out", "{dir}/r", "--resume"], &["{dir}/r", "holds no run to resume", "without --resume"]),
    Case { setup: &["run {dir}/small.toml --backend cpu -q --out {dir}/r"], ..case("resume of a finished run", &["run", "{dir}/small.toml", "--backend", "cpu", "--out", "{dir}/r", "--resume"], &["checkpoint.cbor", "nothing to resume", "--overwrite"]) },
    Case { setup: &["run {dir}/small.toml --backend cpu -q --out {dir}/r"], damage: &[("r/checkpoint.cbor", b"not a checkpoint\n")], ..case("resume from a damaged checkpoint", &["run", "{dir}/small.toml", "--backend", "cpu", "--out", "{dir}/r", "--resume"], &["checkpoint.cbor", "damaged", "--overwrite instead of --resume"]) },
    // A map whose first value is missing: the file ends where CBOR goes on.
    Case { setup: &["run {dir}/small.toml --backend cpu -q --out {dir}/r"], damage: &[("r/checkpoint.cbor", b"\xa1\x66format")], ..case("resume from a checkpoint cut short", &["run", "{dir}/small.toml", "--backend", "cpu", "--out", "{dir}/r", "--resume"], &["{dir}/r/checkpoint.cbor: cannot be read", "cut short, its 8 bytes", "--overwrite instead of --resume"]) },
    Case { killed: true, ..case("resume with another config", &["run", DEFAULT, "--backend", "cpu", "--out", "{dir}/k", "--resume", "--set", "material.q=0.3"], &["the config differs from the one the run in {dir}/k was started with (material.q: 0.1 → 0.3, ", " more)", "--overwrite instead of --resume"]) },
    Case { code: 2, ..case("run resumed and overwritten at once", &["run", "{dir}/small.toml", "--out", "{dir}/r", "--resume", "--overwrite"], &["--resume", "--overwrite", "cannot be used with"]) },
    Case { setup: SHARDS, ..case("merge into one of its shards", &["merge", "--out", "{dir}/a", "{dir}/a", "{dir}/b"], &["{dir}/a", "never writes into its inputs"]) },
    Case { setup: SHARDS, ..case("merge into a shard's subfolder", &["merge", "--out", "{dir}/a/runs/x", "{dir}/a", "{dir}/b"], &["never writes into its inputs"]) },
    Case { setup: SHARDS, ..case("merge of one shard of two", &["merge", "--out", "{dir}/m", "{dir}/a"], &["incomplete", "2/2 not given", "--partial"]) },
    Case { setup: SHARDS, ..case("merge of a shard given twice", &["merge", "--out", "{dir}/m", "{dir}/a", "{dir}/b", "{dir}/a"], &["merge: the shard folder {dir}/a is given twice"]) },
    Case { setup: SHARDS, ..case("merge of a shard inside the merged runs", &["merge", "--out", "{dir}/m", "{dir}/a", "{dir}/m/runs/b"], &["merge: the shard folder {dir}/m/runs/b lies inside {dir}/m/runs", "another --out"]) },
    Case { setup: TWO_OF_ONE, ..case("merge of two folders of one shard", &["merge", "--out", "{dir}/m", "{dir}/a", "{dir}/b", "{dir}/b2"], &["merge: the shard folders {dir}/b and {dir}/b2 both hold shard 2/2"]) },
    Case { setup: OTHER_SHARD, ..case("merge of shards of different sweeps", &["merge", "--out", "{dir}/m", "{dir}/a", "{dir}/c"], &["merge: the shard folder {dir}/c holds a shard of another sweep", "base_config.load", "-0.5"]) },
    case("merge of a folder that is not a sweep", &["merge", "--out", "{dir}/m", "{root}/configs"], &["merge: the shard folder", "sweep_plan.json", "not a sweep folder"]),
];

/// Two shard folders of TINY_SWEEP.
const SHARDS: &[&str] = &[
    SHARD_1,
    "sweep {dir}/sweep.toml --backend cpu -q --shard 2/2 --out {dir}/b",
];

/// Shard 1 of TINY_SWEEP, and shard 2 of the same sweep at another load.
const OTHER_SHARD: &[&str] = &[
    SHARD_1,
    "sweep {dir}/sweep.toml --backend cpu -q --shard 2/2 --out {dir}/c --set load.g=-0.5",
];

/// Shard 1 of TINY_SWEEP, and shard 2 of it twice.
const TWO_OF_ONE: &[&str] = &[
    SHARD_1,
    "sweep {dir}/sweep.toml --backend cpu -q --shard 2/2 --out {dir}/b",
    "sweep {dir}/sweep.toml --backend cpu -q --shard 2/2 --out {dir}/b2",
];

/// A run long enough to be killed after its first checkpoint.
const KILLED: &str =
    "run {root}/configs/default.toml --backend cpu -q --out {dir}/k --checkpoint-every 0.05";

const SHARD_1: &str = "sweep {dir}/sweep.toml --backend cpu -q --shard 1/2 --out {dir}/a";

/// The files every case finds in its folder.
fn standard_files(dir: &Path) {
    let w = |name: &str, text: &str| std::fs::write(dir.join(name), text).unwrap();
    w("sweep.toml", TINY_SWEEP);
    w("small.toml", SMALL);
    w(
        "si.toml",
        "units = \"si\"\n[slider]\nx = 4\ny = 2\n[material]\ne = 1e7\nrho = 1000.0\nl0 = 1e-3\n",
    );
    w(
        "resolution.toml",
        "units = \"si\"\n[slider]\nx = 8\ny = 2\n[material]\ne = 1e7\nrho = 1000.0\nt0 = 1e-4\n[piston]\nv = 0.01\nt_a = 0.001\n[load]\ng = -9.81\n[run]\ndistance = 0.01\n[sweep]\n[[sweep.param]]\nkey = \"resolution.l0\"\nvalues = [0.001, 0.0005]\n",
    );
    w("pistons.toml", &format!("{SMALL}[pistons]\nv = 0.1\n"));
    w("broken.toml", "[slider]\nx = 8\ny = = 2\n");
    w("xz.csv", "x,z\n0.0,0.1\n1.0,0.2\n");
    w("word.csv", "height\n0.1\nhigh\n");
    w("short.csv", "0.1\n0.2\n");
    w("row.csv", "0.1 0.2 0.3\n0.4\n0.5\n");
    for (toml, csv) in [
        ("xz", "xz.csv"),
        ("word", "word.csv"),
        ("short", "short.csv"),
        ("row", "row.csv"),
    ] {
        w(
            &format!("{toml}.toml"),
            &format!("{SMALL}[base.topography]\nkind = \"file\"\npath = \"{csv}\"\n"),
        );
    }
}

fn fill(arg: &str, dir: &Path) -> String {
    arg.replace("{root}", ROOT)
        .replace("{dir}", &dir.display().to_string())
}

fn command(args: &[&str], dir: &Path) -> Command {
    let mut c = Command::new(BIN);
    c.current_dir(dir)
        .env("NODEVICE_SELECT", "1")
        .env("RUST_BACKTRACE", "1")
        .args(args.iter().map(|a| fill(a, dir)));
    c
}

/// Starts [`KILLED`] and kills it (SIGKILL, as a crash would) once
/// `{dir}/k` holds its checkpoint.
fn kill_after_checkpoint(dir: &Path, what: &str) {
    let args: Vec<&str> = KILLED.split(' ').collect();
    let mut child = command(&args, dir)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let checkpoint = dir.join("k").join("checkpoint.cbor");
    let start = std::time::Instant::now();
    while !checkpoint.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "{what}: the run to kill ended before its first checkpoint"
        );
        assert!(
            start.elapsed().as_secs() < 120,
            "{what}: no checkpoint after 120 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
}

#[test]
fn every_kind_of_bad_input_is_refused_clearly_and_changes_nothing() {
    let mut failures = vec![];
    for c in CASES {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        standard_files(dir);
        for (name, text) in c.files {
            std::fs::write(dir.join(name), text).unwrap();
        }
        for s in c.setup {
            let args: Vec<&str> = s.split(' ').collect();
            let o = command(&args, dir).output().unwrap();
            assert!(
                o.status.code() == Some(0),
                "{}: setup {s:?} failed: {}",
                c.what,
                String::from_utf8_lossy(&o.stderr)
            );
        }
        if c.killed {
            kill_after_checkpoint(dir, c.what);
        }
        for (name, bytes) in c.damage {
            std::fs::write(dir.join(name), bytes).unwrap();
        }
        let before = snapshot(dir);
        let o = command(c.args, dir).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        let mut why = vec![];
        if o.status.code() != Some(c.code) {
            why.push(format!("exit status {:?}, not {}", o.status.code(), c.code));
        }
        for n in c.says {
            let n = fill(n, dir);
            if !err.contains(&n) {
                why.push(format!("does not say {n:?}"));
            }
        }
        if err.contains("panicked") || err.contains("backtrace") {
            why.push("panics or prints a backtrace".into());
        }
        if c.code == 1 && err.lines().filter(|l| l.starts_with("error:")).count() != 1 {
            why.push("is not one error line".into());
        }
        if snapshot(dir) != before {
            why.push("changed the folder it ran in".into());
        }
        if !why.is_empty() {
            failures.push(format!(
                "{}: {}\n    {}",
                c.what,
                why.join("; "),
                err.trim()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} kinds of bad input misbehave:\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n")
    );
}

#[test]
fn readme_states_the_count() {
    let readme = std::fs::read_to_string(Path::new(ROOT).join("README.md")).unwrap();
    let claim = format!("{} kinds of bad input", CASES.len());
    assert!(
        readme.contains(&claim),
        "README.md should say \"{claim}\" (tests/bad_input.rs has {} cases)",
        CASES.len()
    );
}

/// `--backend auto` on the CPU says in one line where the runs go: with
/// junction adhesion, which cpu-fast lacks, to the reference, never first
/// "using cpu-fast" and then the reference (issue 26). A run and a sweep;
/// on a hardware GPU it says that instead.
#[test]
fn auto_says_once_where_adhesion_runs_go() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    standard_files(dir);
    let adhesion = "adhesion.break_length=0.01";
    for args in [
        ["run", "{dir}/small.toml", "--out", "{dir}/r"],
        ["sweep", "{dir}/sweep.toml", "--out", "{dir}/s"],
    ] {
        let o = command(&args, dir)
            .args(["-q", "--set", adhesion])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{args:?}: {err}");
        let said: Vec<&str> = err
            .lines()
            .filter(|l| l.starts_with("backend auto:"))
            .collect();
        assert_eq!(said.len(), 1, "{args:?} says more than one line:\n{err}");
        if said[0].contains("hardware GPU") {
            continue;
        }
        assert!(
            said[0].contains("using the CPU reference (f64): ")
                && said[0].contains("junction adhesion ([adhesion]), which cpu-fast lacks")
                && !said[0].contains("using cpu-fast"),
            "{args:?}: {}",
            said[0]
        );
    }
}
