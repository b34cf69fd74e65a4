"""Checks of the Python module `slidefric` against the command line.

Run by tests/python.rs (which builds the module and puts it on the path),
or by hand:

    python3 python/tests/test_slidefric.py BIN OUT

with BIN the slidefric-gpu binary and OUT an empty scratch folder. The
command line is the independent side: the module must give the numbers
and files of the same config run by `slidefric-gpu`, bit for bit.
"""

import csv
import json
import os
import signal
import subprocess
import sys
import threading
import _thread

import numpy as np
import slidefric as sf

BIN, OUT = sys.argv[1], sys.argv[2]
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

SMALL = {
    "slider.x": 16,
    "slider.y": 4,
    "run.distance": 3.0,
    "run.settle_distance": 0.5,
    "run.window": 0.5,
}
SMALL_SET = [f"--set={k}={v}" for k, v in SMALL.items()]
DEFAULT = os.path.join(ROOT, "configs", "default.toml")


def cli(*args):
    r = subprocess.run([BIN, *args], capture_output=True, text=True,
                       env={**os.environ, "NODEVICE_SELECT": "1"})
    assert r.returncode == 0, r.stderr
    return r


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: [r[k] for r in rows] for k in rows[0]}


# What each column holds, by its meaning (python/src/lib.rs, `Kind`):
# counts and indices are int64, flags bool, words lists of str, the rest
# (measurements, and a sweep's swept values) float64.
INT_COLUMNS = {"index", "point", "replica", "seed", "mu_block_samples", "mu_d_windows", "steps", "junctions"}
BOOL_COLUMNS = {"collecting"}
TEXT_COLUMNS = {"id", "status", "error"}


def whole(v):
    """A whole number as the CSV writes it ("12" or "1.2e1"), exactly."""
    try:
        return int(v)
    except ValueError:
        x = float(v)
        assert x == int(x), v
        return int(x)


def same_columns(ours, path, timing=()):
    """Every column of the module's table equals the CSV's, parsed here,
    and has its kind's dtype (those of `timing` only in kind and length)."""
    theirs = read_csv(path)
    assert list(ours) == list(theirs), (list(ours), list(theirs))
    for k, col in theirs.items():
        a = ours[k]
        given = [v for v in col if v]
        if k in TEXT_COLUMNS:
            assert isinstance(a, list), (k, type(a))
            assert a == [v if v else None for v in col], k
            continue
        if k in INT_COLUMNS:
            dtype, parse = np.int64, whole
        elif k in BOOL_COLUMNS:
            dtype, parse = np.bool_, {"true": True, "false": False}.__getitem__
        else:
            dtype, parse = np.float64, float
        assert isinstance(a, np.ndarray) and a.dtype == dtype, (k, type(a), getattr(a, "dtype", None))
        assert len(a) == len(col), k
        if k in timing:
            continue
        if isinstance(a, np.ma.MaskedArray):
            assert a.mask.tolist() == [not v for v in col], k
            a = a.compressed()
        else:
            assert len(given) == len(col), k
        want = np.array([parse(v) for v in given], dtype=dtype)
        # Bit for bit: the same values, and for float64 the same bits.
        assert a.tolist() == want.tolist() and np.array_equal(a.view(np.uint8), want.view(np.uint8)), k


def folder(name):
    return os.path.join(OUT, name)


def test_resolve_is_the_default_config_with_overrides():
    p = sf.resolve(set={"piston.v": 0.3})
    q = sf.resolve(DEFAULT)
    assert p["v"] == 0.3 and q["v"] != 0.3
    assert sf.resolve(DEFAULT, set={"piston.v": 0.3}) == p
    assert sf.resolve(DEFAULT, set=["piston.v=0.3"]) == p


def test_a_run_gives_the_command_lines_numbers_bit_for_bit():
    cli("run", DEFAULT, "--backend", "cpu", "-q", "--out", folder("cli"), *SMALL_SET)
    r = sf.run(DEFAULT, set=SMALL, backend="cpu", out=folder("py"))
    assert r["status"] == "completed"
    with open(os.path.join(folder("cli"), "summary.json")) as f:
        theirs = json.load(f)
    for k in ["results", "params", "config_hash", "steps_done", "status"]:
        assert r["summary"][k] == theirs[k], k
    same_columns(r["timeseries"], os.path.join(folder("cli"), "timeseries.csv"))
    same_columns(r["timeseries"], os.path.join(folder("py"), "timeseries.csv"))
    assert os.path.exists(os.path.join(folder("py"), "mu_t.png"))
    # Without out nothing is written, and the numbers are the same.
    s = sf.run(DEFAULT, set=SMALL, backend="cpu")
    assert s["summary"]["results"] == r["summary"]["results"]
    same_columns(s["timeseries"], os.path.join(folder("cli"), "timeseries.csv"))
    ts = s["timeseries"]
    assert ts["junctions"].dtype == np.int64 and ts["junctions"].max() > 0
    assert ts["collecting"].dtype == np.bool_ and ts["collecting"].any() and not ts["collecting"].all()
    assert all(ts[k].dtype == np.float64 for k in ts if k not in ("junctions", "collecting")), \
        {k: ts[k].dtype for k in ts}
    # f32 is another backend, with numbers of its own that are close.
    f = sf.run(DEFAULT, set=SMALL, backend="cpu", precision="f32")
    mu, mu32 = r["summary"]["results"]["mu_d"]["mean"], f["summary"]["results"]["mu_d"]["mean"]
    assert mu32 != mu and abs(mu32 - mu) < 1e-3, (mu, mu32)


def raises(needles, **kw):
    try:
        sf.run(**kw)
    except sf.SlidefricError as e:
        for n in needles:
            assert n in str(e), (n, str(e))
        return
    raise AssertionError(f"no error for {kw}")


def test_bad_input_names_the_key_and_writes_nothing():
    raises(["material.k1", "-5", "positive"], set={"material.k1": -5})
    raises(["slider.wheels", "unknown field"], set={"slider.wheels": 4})
    raises(["material.q", "NaN"], set={"material.q": float("nan")})
    raises(["backend=\"cuda\"", "cpu-fast"], backend="cuda")
    raises(["set:", "dict"], set=3)
    raises(["set[\"piston.v\"]", "not a config value"], set={"piston.v": object()})
    raises(["threads=2", "cpu-fast"], backend="cpu", threads=2)
    raises(["precision=\"f64\"", "backend=\"cpu\""], backend="cpu-fast", precision="f64")
    raises(["checkpoint_every=-1"], out=folder("never"), checkpoint_every=-1.0)
    raises(["checkpoint_every", "out="], checkpoint_every=5.0)
    raises(["threads=-1", "≥ 1"], backend="cpu-fast", threads=-1)
    raises(["threads=2.5", "≥ 1"], backend="cpu-fast", threads=2.5)
    raises(["adapter", "no adapters"], backend="cpu", adapter="llvmpipe")
    raises(["out="], resume=True)
    raises(["config and text"], config=DEFAULT, text="[slider]")
    raises(["nope.toml"], config=folder("nope.toml"))
    assert not os.path.exists(folder("never"))
    # A folder that holds a run is refused unless overwrite.
    raises(["already holds", "overwrite=True"], set=SMALL, out=folder("py"))
    sf.run(DEFAULT, set=SMALL, out=folder("py"), overwrite=True)


def test_the_type_stubs_follow_the_module():
    import ast
    import inspect
    stubs = ast.parse(open(os.path.join(ROOT, "python", "slidefric.pyi")).read())
    funcs = {f.name: f for f in stubs.body if isinstance(f, ast.FunctionDef)}
    assert sorted(funcs) == ["resolve", "run", "sweep"], sorted(funcs)
    for name, f in funcs.items():
        real = inspect.signature(getattr(sf, name)).parameters.values()
        a = f.args
        ours = [(x.arg, "positional") for x in a.args] + [(x.arg, "keyword") for x in a.kwonlyargs]
        kinds = {inspect.Parameter.POSITIONAL_OR_KEYWORD: "positional",
                 inspect.Parameter.KEYWORD_ONLY: "keyword"}
        assert ours == [(p.name, kinds[p.kind]) for p in real], (name, ours)
        defaults = [None] * (len(a.args) - len(a.defaults)) + a.defaults + a.kw_defaults
        for d, p in zip(defaults, real):
            want = None if p.default is inspect.Parameter.empty else repr(p.default)
            got = None if d is None else repr(ast.literal_eval(d))
            assert got == want, (name, p.name, got, want)


def test_warnings_reach_python():
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        config = os.path.join(ROOT, "configs", "sweep-velocity.toml")
        r = sf.run(config, set=SMALL)
    said = [str(w.message) for w in caught]
    assert any("[sweep] table" in m for m in said), said
    assert any("[sweep] table" in m for m in r["warnings"]), r["warnings"]


def test_ctrl_c_stops_keeps_a_checkpoint_and_resume_completes_bit_for_bit():
    long = {**SMALL, "run.distance": 120.0, "base.length": 300}  # 3.7 s here beside a build
    whole = sf.run(DEFAULT, set=long, backend="cpu")
    # A process started in the background by a shell without job control
    # inherits SIGINT ignored, and interrupt_main then does nothing: give
    # Ctrl-C its Python meaning for this test.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    try:
        sf.run(DEFAULT, set=long, backend="cpu", out=folder("stopped"))
        raise AssertionError("the run was not interrupted")
    except KeyboardInterrupt:
        pass
    timer.join()
    with open(os.path.join(folder("stopped"), "summary.json")) as f:
        assert json.load(f)["status"] == "interrupted"
    assert os.path.exists(os.path.join(folder("stopped"), "checkpoint.cbor"))
    r = sf.run(DEFAULT, set=long, backend="cpu", out=folder("stopped"), resume=True)
    assert r["status"] == "completed"
    assert r["summary"]["results"] == whole["summary"]["results"]
    ts = os.path.join(folder("stopped"), "timeseries.csv")
    same_columns(whole["timeseries"], ts)
    same_columns(r["timeseries"], ts)  # the whole run, not the rows since the checkpoint
    assert not os.path.exists(os.path.join(folder("stopped"), "checkpoint.cbor"))


def test_a_sweep_gives_the_command_lines_table():
    config = os.path.join(ROOT, "configs", "sweep-velocity.toml")
    small = {**SMALL, "sweep.replicas": 1,
             "sweep.param": [{"key": "piston.v", "values": [0.1, 0.3]}]}
    sets = SMALL_SET + ["--set=sweep.replicas=1",
                        "--set=sweep.param=[{key = \"piston.v\", values = [0.1, 0.3]}]"]
    cli("sweep", config, "--backend", "cpu", "-q", "--out", folder("sweep_cli"), *sets)
    s = sf.sweep(config, set=small, out=folder("sweep_py"))
    assert (s["completed"], s["failed"], s["skipped"]) == (2, 0, 0)
    same_columns(s["runs"], os.path.join(folder("sweep_cli"), "runs.csv"), timing=["wall_time_s"])
    runs = s["runs"]
    assert runs["mu_d_mean"].dtype == np.float64 and len(runs["mu_d_mean"]) == 2
    assert runs["piston.v"].dtype == np.float64 and runs["piston.v"].tolist() == [0.1, 0.3]
    for k in ["index", "point", "replica", "seed", "mu_d_windows", "steps"]:
        assert type(runs[k]) is np.ndarray and runs[k].dtype == np.int64, (k, runs[k])
    assert runs["index"].tolist() == [0, 1] and runs["replica"].tolist() == [0, 0], runs
    assert runs["seed"][0] == runs["seed"][1] and runs["steps"].min() > 0
    # Every column a kind names is one of the tables'.
    named = INT_COLUMNS | BOOL_COLUMNS | TEXT_COLUMNS
    assert named <= set(runs) | set(sf.run(DEFAULT, set=SMALL)["timeseries"]), named
    assert s["runs"]["status"] == ["completed", "completed"]
    with open(os.path.join(folder("sweep_cli"), "sweep.json")) as f:
        theirs = json.load(f)
    assert s["sweep"]["points"] == theirs["points"] and len(theirs["points"]) == 2
    again = sf.sweep(config, set=small, out=folder("sweep_py"), resume=True)
    assert (again["completed"], again["skipped"]) == (0, 2)
    # A run that fails: its numbers are masked, never NaN.
    bad = {**small, "sweep.param": [{"key": "integrator.dt", "values": [0.001, 5.0]}]}
    f = sf.sweep(config, set=bad, out=folder("sweep_failed"))
    assert (f["completed"], f["failed"]) == (1, 1)
    mu = f["runs"]["mu_d_mean"]
    assert isinstance(mu, np.ma.MaskedArray) and mu.mask.tolist() == [False, True]
    # Its counts too, and they stay int64.
    for k in ["mu_d_windows", "steps"]:
        c = f["runs"][k]
        assert isinstance(c, np.ma.MaskedArray) and c.dtype == np.int64, (k, c)
        assert c.mask.tolist() == [False, True] and c[0] > 0, (k, c)
    assert f["runs"]["index"].dtype == np.int64 and f["runs"]["index"].tolist() == [0, 1]
    assert f["runs"]["status"] == ["completed", "failed"]
    assert "integrator.dt" in f["runs"]["error"][1] and f["runs"]["error"][0] is None
    same_columns(f["runs"], os.path.join(folder("sweep_failed"), "runs.csv"), timing=["wall_time_s"])
    for kw, needles in [(dict(shard="2/4"), ["shard=2/4", "(k, n)"]),
                        (dict(shard=(3, 2)), ["shard", "3/2"]),
                        (dict(threads=0), ["threads=0", "≥ 1"])]:
        try:
            sf.sweep(config, set=small, out=folder("never"), **kw)
            raise AssertionError(f"no error for {kw}")
        except sf.SlidefricError as e:
            for n in needles:
                assert n in str(e), (n, str(e))
    assert not os.path.exists(folder("never"))
    try:
        sf.sweep(DEFAULT, out=folder("no_sweep"))
        raise AssertionError("a run config was swept")
    except sf.SlidefricError as e:
        assert "no sweep" in str(e), str(e)


if __name__ == "__main__":
    tests = [v for k, v in sorted(globals().items()) if k.startswith("test_")]
    for t in tests:
        t()
        print("ok", t.__name__)
    print(f"{len(tests)} passed")
