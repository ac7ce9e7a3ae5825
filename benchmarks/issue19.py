"""Issue 19 figures, each beside the baseline commit's CLI or its floor, from one run.

Sections (all measured in this one run; nothing is asserted):
  1. start-up: the interpreter, numpy, and what ``gustloads run`` imports (``-X importtime``),
     current tree and baseline; which heavy modules (scipy, matplotlib, dask, numpy.f2py ...)
     a run has imported at its end; the start of a 2-worker process pool;
  2. decks/gta_cs25.yaml end to end at -j2, current and baseline CLI interleaved;
  3. where the current -j1 run of that deck spends its time, stage by stage, each stage
     beside a floor measured on the same arrays (bare numpy/h5py operations);
  4. a synthetic model of Loads Kernel's DC3 size (25 modes of which 5 rigid, 1056 boxes,
     32 k), 8 gradients + 1 von Karman case, default settings, whole-process ``gustloads run``;
  5. state space against the frequency domain on one CS-25 sweep (GTA, 45 gradients x 2
     speeds), and the state-space peaks against the baseline's recursion;
  6. the timeline of the current -j2 run of decks/gta_cs25.yaml (GUSTLOADS_TIMELINE): the
     parent's phases (wall and CPU), when each worker is busy and when it waits.

The baseline is a git worktree of ``--baseline`` (default 800d887: main before issue 19 landed)
made in a temporary folder. Usage: python benchmarks/issue19.py [--baseline REV] [--rounds N]
"""

from __future__ import annotations

import argparse
import ast
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gustloads.threads import one_blas_thread  # noqa: E402

one_blas_thread()  # before numpy loads (children inherit the variables)

import numpy as np  # noqa: E402
import proctree  # noqa: E402  (benchmarks/, this script's folder)

BASELINE = "800d887"
"""main just before issue 19's transform, peak, start-up and modal-recursion changes landed."""
DAY_START = "f9bbf6c"
"""main at the start of issue 19's second round (2026-12-17, 16:40 UTC): section 2 runs it too."""


PYCACHE: dict = {}
"""Per tree, a private bytecode cache (PYTHONPYCACHEPREFIX): imports are timed with compiled
bytecode at hand, as an installed package has it, even where the session sets
PYTHONDONTWRITEBYTECODE (then every import compiles its source: about 0.15 s for gustloads);
the worktrees themselves stay free of __pycache__."""


def _env(tree: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(tree)
    if tree in PYCACHE:
        env["PYTHONPYCACHEPREFIX"] = str(PYCACHE[tree])
    return env


def warm_bytecode(trees: dict, tmp: Path) -> None:
    """Fill each tree's private bytecode cache (one ``gustloads run`` of the typical section)."""
    for name, tree in trees.items():
        PYCACHE[tree] = tmp / f"pycache-{name}"
        _cli(tree, "run", ROOT / "decks" / "typical_section.yaml", "-o", tmp / "warm.h5",
             "--overwrite", "-q")


def _cli(tree: Path, *args, importtime: bool = False):
    """Run ``python -m gustloads.cli ARGS`` with ``tree`` on the path: (wall s, completed).

    The completed process carries ``cpu``: its user + system CPU seconds (what survives a
    loaded machine, where the wall time waits for a core).
    """
    import resource

    cmd = [sys.executable] + (["-X", "importtime"] if importtime else []) + \
        ["-m", "gustloads.cli", *map(str, args)]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=_env(tree), cwd=tree)
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    r.cpu = r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime
    return wall, r


def _import_total(stderr: str) -> float:
    """Sum of the top-level cumulative import times of an ``-X importtime`` log, s."""
    total = 0
    for line in stderr.splitlines():
        m = re.match(r"import time:\s+\d+ \|\s+(\d+) \| (\S.*)$", line)
        if m and not m.group(2).startswith(" "):
            total += int(m.group(1))
    return total * 1e-6


def _run_seconds(stderr: str) -> float:
    m = re.findall(r"^wrote .* in ([0-9.]+) s", stderr, flags=re.M)
    return float(m[-1]) if m else float("nan")


def _load() -> str:
    return "load average " + ", ".join(f"{x:.1f}" for x in os.getloadavg())


def baseline_tree(rev: str, tmp: Path) -> Path:
    path = tmp / f"baseline-{rev}"
    r = subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), rev],
                       capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f"cannot make a worktree of {rev}: {r.stderr.strip()}")
    return path


def section_startup(trees: dict, tmp: Path):
    print("== 1. start-up ==")
    deck = ROOT / "decks" / "typical_section.yaml"
    fl = {}
    for name, code in (("python -c pass", "pass"), ("python -c 'import numpy'", "import numpy")):
        fl[name] = min(_timed([sys.executable, "-c", code]) for _ in range(3))
    best = {}
    for name, tree in trees.items():
        imp, wall = [], []
        for _ in range(3):
            w, r = _cli(tree, "run", deck, "-o", tmp / "ts.h5", "--overwrite", "-q",
                        importtime=True)
            imp.append(_import_total(r.stderr))
            w, r = _cli(tree, "run", deck, "-o", tmp / "ts.h5", "--overwrite", "-q")
            wall.append(w)
        best[name] = (min(imp), min(wall))
        print(f"{name:>9}: imports of `gustloads run` {min(imp):.3f} s (-X importtime, best of "
              f"3), whole process on the 3-case typical-section deck {min(wall):.3f} s")
    print("floors: " + ", ".join(f"{k} {v:.3f} s" for k, v in fl.items()))
    dc3 = _dc3_deck(tmp)
    for name, tree in trees.items():
        for label, d in (("typical-section deck (builtin: Theodorsen needs scipy.special)", deck),
                         ("DC3-size model file, open loop", dc3)):
            print(f"{name:>9}: heavy modules after `gustloads run` of the {label}: "
                  f"{_heavy_modules(tree, d, tmp) or 'none'}")
    for name, tree in trees.items():
        tot, n, by = _import_self_times(tree, dc3, tmp)
        print(f"{name:>9}: imports of `gustloads run` on the DC3-size model, each module's least "
              f"self time over 5 runs summed (robust on a loaded machine): {tot:.3f} s, {n} "
              f"modules; " + ", ".join(f"{k} {v:.3f}" for k, v in by))
    for name, tree in trees.items():
        w = [_pool_start(tree, tmp) for _ in range(3)]
        print(f"{name:>9}: a 2-worker process pool until both workers have the solver imported "
              f"(gustloads.runner.solve_job): best of 3 {min(w):.3f} s wall")
    imp, wall = best["current"]
    numpy_floor = fl["python -c 'import numpy'"]
    print(f"  ratios: whole process / `import numpy` process {wall / numpy_floor:.2f}"
          + ("" if "baseline" not in best else
             f"; baseline / current: imports {best['baseline'][0] / imp:.2f}, whole process "
             f"{best['baseline'][1] / wall:.2f}"))


HEAVY = ("scipy", "scipy.linalg", "scipy.special", "scipy.signal", "scipy.optimize",
         "scipy.interpolate", "scipy.spatial", "matplotlib", "dask", "numpy.f2py",
         "numpy.testing", "numpy.ma", "charset_normalizer")
"""Modules a run should import only where it uses them (issue 19: scipy's array-API layer
copies numpy's namespace and so imports numpy.f2py, numpy.testing and numpy.ma)."""

_HEAVY_PROBE = """
import sys
from gustloads.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print("HEAVY:" + ",".join(m for m in %r if m in sys.modules))
"""


def _heavy_modules(tree: Path, deck: Path, tmp: Path) -> str:
    """Which of :data:`HEAVY` a `gustloads run -j 1` of ``deck`` has imported at its end."""
    r = subprocess.run([sys.executable, "-c", _HEAVY_PROBE % (HEAVY,), "run", str(deck), "-o",
                        str(tmp / "heavy.h5"), "--overwrite", "-q"], capture_output=True,
                       text=True, env=_env(tree), cwd=deck.parent)
    lines = [x for x in r.stdout.splitlines() if x.startswith("HEAVY:")]
    return lines[-1][6:] if lines else f"(failed: {r.stderr.strip()[-200:]})"


def _import_self_times(tree: Path, deck: Path, tmp: Path, runs: int = 5):
    """Sum over modules of the least self import time of ``runs`` `gustloads run` processes.

    Returns
    -------
    total : float
        s.
    count : int
        Modules imported.
    by_package : list of (str, float)
        The eight largest top-level packages' shares, s.
    """
    best: dict = {}
    for _ in range(runs):
        _, r = _cli(tree, "run", deck, "-o", tmp / "imp.h5", "-j", "1", "-q", "--overwrite",
                    importtime=True)
        for line in r.stderr.splitlines():
            m = re.match(r"import time:\s+(\d+) \|\s+\d+ \| \s*(\S+)", line)
            if m:
                best[m.group(2)] = min(best.get(m.group(2), 1 << 62), int(m.group(1)))
    by: dict = {}
    for k, v in best.items():
        by[k.split(".")[0]] = by.get(k.split(".")[0], 0) + v * 1e-6
    top = sorted(by.items(), key=lambda kv: -kv[1])[:8]
    return sum(best.values()) * 1e-6, len(best), top


_POOL_PROBE = """
import sys, time
t = time.perf_counter()
from gustloads.threads import one_blas_thread
one_blas_thread()
import gustloads.runner  # what the CLI's parent has imported when it starts the pool
from gustloads.runner.executors import ProcessExecutor
t0 = time.perf_counter()
pool = ProcessExecutor(2)._pool(2)
futs = [pool.submit(exec, "import gustloads.runner.solve_job") for _ in range(2)]
for f in futs:
    f.result()
print("POOL:", time.perf_counter() - t0)
pool.shutdown()
"""


def _pool_start(tree: Path, tmp: Path) -> float:
    """Wall time from creating a 2-worker pool to both workers holding the solver, s."""
    r = subprocess.run([sys.executable, "-c", _POOL_PROBE], capture_output=True, text=True,
                       env=_env(tree), cwd=tmp)
    m = re.findall(r"^POOL: ([0-9.]+)", r.stdout, flags=re.M)
    return float(m[-1]) if m else float("nan")


def _timed(cmd) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, capture_output=True)
    return time.perf_counter() - t


def _compare(a, b) -> str:
    """Largest peak difference over the larger |peak| of the case and output, and rms; the
    peaks' times (s), and the correlated loads (output j at output i's peak) over output j's
    larger |peak| in the case (they follow t_peak, ill-conditioned at a flat peak)."""
    from gustloads.results import read_results

    ra, rb = read_results(a), read_results(b)
    common = [n for n in rb.output_names if n in ra.output_names]  # outputs both know
    ia = [list(ra.output_names).index(n) for n in common]
    ib = [list(rb.output_names).index(n) for n in common]
    keys = ("peak_max", "peak_min", "rms", "t_peak_max", "t_peak_min")
    pa = {k: np.asarray(ra.results[k], float)[:, ia] for k in keys}
    pb = {k: np.asarray(rb.results[k], float)[:, ib] for k in keys}
    scale = np.maximum(np.abs(pb["peak_max"]), np.abs(pb["peak_min"]))
    scale = np.where(scale > 0, scale, 1.0)
    ok = np.isfinite(pb["peak_max"])
    dp = max(float(np.max(np.abs(pa[k] - pb[k])[ok] / scale[ok])) for k in ("peak_max",
                                                                              "peak_min"))
    okr = np.isfinite(pb["rms"]) & (pb["rms"] > 0)
    dr = float(np.max(np.abs(pa["rms"][okr] / pb["rms"][okr] - 1))) if okr.any() else 0.0
    text = f"peaks differ by <= {dp:.1e} of the peak, rms by <= {dr:.1e} (relative)"
    with np.errstate(invalid="ignore"):
        dt = max(float(np.max(np.abs(pa[k] - pb[k]), initial=0.0,
                              where=ok & np.isfinite(pa[k]) & np.isfinite(pb[k])))
                 for k in ("t_peak_max", "t_peak_min"))
    text += f"; t_peak by <= {dt:.1e} s"
    if (ra.correlated_max is not None and rb.correlated_max is not None
            and np.array_equal(ra.correlated_index, rb.correlated_index)):
        rows = np.asarray(rb.correlated_index)
        dc = 0.0
        for ca, cb in ((ra.correlated_max, rb.correlated_max),
                       (ra.correlated_min, rb.correlated_min)):
            xa = np.asarray(ca, float)[:, ia][:, :, ia]
            xb = np.asarray(cb, float)[:, ib][:, :, ib]
            with np.errstate(invalid="ignore"):
                d = np.abs(xa - xb) / scale[rows][:, None, :]
            dc = max(dc, float(np.max(d, where=np.isfinite(d), initial=0.0)))
        text += f", correlated loads by <= {dc:.1e} of the output's peak"
    return text


def _cli_tree_cpu(tree: Path, *args) -> tuple[float, float, subprocess.CompletedProcess]:
    """Run the CLI; return (wall s, CPU s of the whole process tree, completed).

    Every process of the tree (the run, a fork server and the workers it forks,
    which are no waited-for children of the run, so RUSAGE_CHILDREN misses
    them) is sampled every 10 ms for its own user + system time; the last sample
    of each counts (up to 10 ms short per process)."""
    cmd = [sys.executable, "-m", "gustloads.cli", *map(str, args)]
    last: dict = {}
    t = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=_env(tree), cwd=tree)
    while p.poll() is None:
        for q in proctree.tree(p.pid):
            c = proctree.own_cpu(q)
            if c is not None:
                last[q] = c
        time.sleep(0.01)
    wall = time.perf_counter() - t
    out, err = p.communicate()
    return wall, sum(last.values()), subprocess.CompletedProcess(cmd, p.returncode, out, err)


def section_deck(trees: dict, tmp: Path, rounds: int):
    print("\n== 2. decks/gta_cs25.yaml (10,647 cases) end to end at -j2 ==")
    deck = ROOT / "decks" / "gta_cs25.yaml"
    walls: dict = {k: [] for k in trees}
    cpus: dict = {k: [] for k in trees}
    for _ in range(rounds):
        for name, tree in trees.items():  # interleaved: each round sees the same load
            w, cpu, r = _cli_tree_cpu(tree, "run", deck, "-o", tmp / f"cs25_{name}.h5", "-j",
                                      "2", "-q", "--overwrite")
            if r.returncode not in (0, 3):
                print(f"{name}: failed: {r.stderr.strip()[-300:]}")
                return
            walls[name].append(w)
            cpus[name].append(cpu)
    for name, ws in walls.items():
        print(f"{name:>22}: wall {', '.join(f'{w:.2f}' for w in ws)} s (start-up included), "
              f"best {min(ws):.2f} s, {10647 / min(ws):.0f} cases/s; CPU (user + sys of every "
              f"process of the run: parent, fork server, workers; sampled) best "
              f"{min(cpus[name]):.2f} s")
    for name in trees:
        if name == "current":
            continue
        ratios = [b / c for b, c in zip(walls[name], walls["current"])]
        cr = [b / c for b, c in zip(cpus[name], cpus["current"])]
        print(f"{name} / current, each round: wall {', '.join(f'{x:.2f}' for x in ratios)}; "
              f"CPU {', '.join(f'{x:.2f}' for x in cr)}; "
              f"{_compare(tmp / 'cs25_current.h5', tmp / f'cs25_{name}.h5')}")
    print(f"({_load()})")


def section_stages():
    """-j1 in process, each stage's time accumulated, then each floor on the recorded sizes."""
    print("\n== 3. stages of the current -j1 run of decks/gta_cs25.yaml, each beside a floor ==")
    import h5py

    import gustloads.results as results
    import gustloads.runner.solve_job as solve_job
    import gustloads.solver as solver
    from gustloads.deck import load_deck
    from gustloads.runner import run_deck

    acc: dict = {}
    cpu: dict = {}  # the same stages in CPU time of the calling thread: readable on a busy host
    sizes: dict = {"ifft": [], "frf": [], "peaks": [], "corr": []}

    def timed(owner, name, key, record=None):
        fn = getattr(owner, name)

        def wrapper(*a, **k):
            t, c = time.perf_counter(), time.thread_time()
            out = fn(*a, **k)
            acc[key] = acc.get(key, 0.0) + time.perf_counter() - t
            cpu[key] = cpu.get(key, 0.0) + time.thread_time() - c
            if record:
                record(a, k, out)
            return out

        setattr(owner, name, wrapper)
        return owner, name, fn

    def rec_ifft(a, k, out):
        sizes["ifft"].append((a[0].shape, k["n"]))

    def rec_frf(a, k, out):
        sizes["frf"].append((out.omega.size, out.xi.shape[1]))

    def rec_peaks(a, k, out):
        sizes["peaks"].append(np.shape(a[0]))

    def rec_corr(a, k, out):
        sizes["corr"].append((np.shape(a[0]), np.shape(a[3])))

    orig = [timed(solver, "discrete_batch", "discrete transforms, peaks, correlated"),
            timed(np.fft, "irfft", "  inverse FFTs", rec_ifft),
            timed(solver, "bandlimited_peaks", "  peaks (band-limited)", rec_peaks),
            # the peak search's first pass, made after each part's transform (p10a)
            timed(solver, "segment_extremes", "  peaks (band-limited)"),
            timed(solver, "values_at_times", "  correlated values", rec_corr),
            timed(solver, "frequency_response", "frequency responses", rec_frf),
            timed(solver, "turbulence_stats", "continuous statistics"),
            timed(solver, "output_covariance", "continuous covariances"),
            timed(solve_job, "stability", "stability counts"),
            timed(results.ResultsWriter, "write", "results writing (HDF5, journal)"),
            timed(results.ResultsWriter, "finish", "results finish (checksum, rename)")]
    with tempfile.TemporaryDirectory() as t:
        try:
            t0 = time.perf_counter()
            d = load_deck(ROOT / "decks" / "gta_cs25.yaml")
            acc["deck expansion"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            run_deck(d, Path(t) / "o.h5", deck_file=ROOT / "decks" / "gta_cs25.yaml",
                     processes=1, overwrite=True)
            total = time.perf_counter() - t0 + acc["deck expansion"]
        finally:
            for owner, name, fn in orig:
                setattr(owner, name, fn)
        with h5py.File(Path(t) / "o.h5", "r") as f:  # what the floor of writing writes
            written = {k: f[k][()] for k in ("results/peak_max", "correlated/max")}
    floors = _stage_floors(sizes, written)
    print(f"{'stage':<38} {'time s':>8} {'CPU s':>8} {'share':>6} {'floor s':>8} {'ratio':>6}  "
          f"floor")
    top = 0.0
    for k, v in acc.items():
        fl, what = floors.get(k, (float("nan"), ""))
        top += 0 if k.startswith(" ") else v
        c = cpu.get(k, float("nan"))
        print(f"{k:<38} {v:8.3f} {c:8.3f} {v / total:6.1%} {fl:8.3f} {v / fl:6.1f}  {what}")
    rest = total - top
    print(f"{'rest (runner, cases, parent)':<38} {rest:8.3f} {rest / total:6.1%}")
    h5 = acc.get("results writing (HDF5, journal)", 0) + acc.get(
        "results finish (checksum, rename)", 0)
    print(f"total {total:.3f} s in process at -j1 (start-up excluded); results writing and "
          f"finish {h5 / total:.1%} of it ({_load()})")


def _best(fn, rounds=3) -> float:
    out = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def _stage_floors(sizes: dict, written: dict) -> dict:
    """Bare numpy/h5py operations of the stages' own sizes (best of 3 each, summed)."""
    import h5py

    from gustloads.stats import KERNEL_HALF_WIDTH

    rng = np.random.default_rng(0)
    fl = {}
    t = 0.0
    for shape, n in sizes["ifft"]:
        C = rng.normal(size=shape) + 1j * rng.normal(size=shape)
        t += _best(lambda C=C, n=n: np.fft.irfft(C, n=n, axis=-1))
    fl["  inverse FFTs"] = (t, "numpy irfft of spectra of the same sizes")
    t = 0.0
    for shape in sizes["peaks"]:
        y = rng.normal(size=shape)
        t += _best(lambda y=y: (y.argmax(axis=1), y.argmin(axis=1)))
    fl["  peaks (band-limited)"] = (t, "argmax and argmin of the same samples (two passes)")
    t = 0.0
    taps = 2 * KERNEL_HALF_WIDTH
    for (nb, m, _), (_, q) in sizes["corr"]:
        g = rng.normal(size=(nb, q, m, taps))
        w = rng.normal(size=(nb, q, taps))
        t += _best(lambda g=g, w=w: np.einsum("bqmk,bqk->bqm", g, w))
    fl["  correlated values"] = (t, f"the {taps}-tap products alone, taps gathered beforehand")
    fl["discrete transforms, peaks, correlated"] = (
        sum(fl[k][0] for k in ("  inverse FFTs", "  peaks (band-limited)",
                               "  correlated values")), "the sum of the three floors below")
    t = 0.0
    for nf, n in sizes["frf"]:
        Z = rng.normal(size=(nf, n, n)) + 1j * rng.normal(size=(nf, n, n))
        b = rng.normal(size=(nf, n, 1)) + 0j
        t += _best(lambda Z=Z, b=b: np.linalg.solve(Z, b))
    fl["frequency responses"] = (t, "numpy.linalg.solve of the reduced systems alone")
    ncase, ny = written["results/peak_max"].shape
    nd = written["correlated/max"].shape[0]
    arr = rng.normal(size=(ncase, ny))
    corr = rng.normal(size=(nd, ny, ny))
    with tempfile.TemporaryDirectory() as tmp:
        def h5():
            with h5py.File(Path(tmp) / "f.h5", "w") as f:
                for k in range(10):
                    f[f"r{k}"] = arr
                f["cmax"] = corr
                f["cmin"] = corr
                f.flush()
        t = _best(h5)
    fl["results writing (HDF5, journal)"] = (
        t, f"h5py: 10 ({ncase}, {ny}) arrays and 2 ({nd}, {ny}, {ny}) as whole slabs")
    return fl


def _dc3_deck(tmp: Path) -> Path:
    from gustloads.builtin.synthetic import PRESET_DC3, synthetic_model
    from gustloads.model.hdf5 import write_model

    deck = tmp / "dc3.yaml"
    if deck.exists():  # sections 1 and 4 share it
        return deck
    write_model(synthetic_model(**PRESET_DC3), tmp / "dc3.h5")
    grads = ", ".join(f"{h:.3f}" for h in np.geomspace(9.0, 107.0, 8))
    deck.write_text("format: gustloads-deck/1\nname: dc3-size\nmodel: dc3.h5\n"
                    "flight: {mach: 0.1, tas_mps: 50.0, density_kgm3: 0.3}\n"
                    "gusts:\n"
                    f"  - {{kind: discrete, gradient_m: [{grads}], amplitude_mps: 1.0}}\n"
                    "  - {kind: continuous, spectrum: von-karman, scale_m: 762.0, "
                    "sigma_mps: 1.0}\n"
                    "solver: {extrapolation: hold}\n")
    return deck


_SOLVE_TIMER = """
import sys, time
from pathlib import Path
from gustloads.threads import one_blas_thread
one_blas_thread()
import gustloads.runner.pipeline as pipeline
from gustloads.deck import load_deck
acc = [0.0, 0.0]
run_job = pipeline.run_job
def timed(*a, **k):
    t, c = time.perf_counter(), time.process_time()
    try:
        return run_job(*a, **k)
    finally:
        acc[0] += time.perf_counter() - t
        acc[1] += time.process_time() - c
pipeline.run_job = timed
deck = Path(sys.argv[1])
# twice: the first run's solving is what a CLI process pays (lazy imports, per-process
# caches such as interpolation weights and rational fits filled); the second's has them
out = []
for _ in range(2):
    acc[:] = [0.0, 0.0]
    pipeline.run_deck(load_deck(deck), sys.argv[2], deck_file=deck, processes=1, overwrite=True)
    out += acc
print(*out)
"""


def _solve_seconds(tree: Path, deck: Path, out: Path) -> tuple[float, float, float, float]:
    """Wall and CPU time inside ``run_job`` (every case solved, nothing written), s.

    The second of two runs in one fresh process at -j1 (lazy imports and per-process
    caches, e.g. the state-space methods' rational fit, are then paid: their cost is in
    the whole-process figures), then the first run's (what one CLI process pays); the
    CPU time is the figure that survives a loaded machine (a run that waits for a core
    does not count its wait).

    Returns
    -------
    wall, cpu, first_wall, first_cpu : float
    """
    r = subprocess.run([sys.executable, "-c", _SOLVE_TIMER, str(deck), str(out)],
                       capture_output=True, text=True, env=_env(tree), cwd=deck.parent)
    try:
        w1, c1, w, c = (float(x) for x in r.stdout.strip().splitlines()[-1].split())
        return w, c, w1, c1
    except (ValueError, IndexError):
        return (float("nan"),) * 4


DC3_SOLVE_GOAL = 0.1
"""Issue 19: seconds of solving for the 9 DC3-size cases at -j1."""
DC3_WHOLE_GOAL = 1.0
"""Issue 19: seconds of the whole ``gustloads run`` process on that deck."""


def section_dc3(trees: dict, tmp: Path, rounds: int):
    print("\n== 4. Loads Kernel's DC3 size (synthetic: 25 modes, 5 rigid, 1056 boxes, 32 k), "
          "8 gradients + 1 von Karman, default settings, -j1 ==")
    deck = _dc3_deck(tmp)
    best: dict = {}
    for _ in range(rounds):
        for name, tree in trees.items():  # interleaved: the same load for both trees
            w, r = _cli(tree, "run", deck, "-o", tmp / f"dc3_{name}.h5", "-j", "1",
                        "--overwrite")
            if r.returncode not in (0, 3):
                print(f"{name}: failed: {r.stderr.strip()[-300:]}")
                continue
            _, ri = _cli(tree, "run", deck, "-o", tmp / f"dc3_{name}.h5", "-j", "1", "-q",
                         "--overwrite", importtime=True)
            sv, sc, fv, fc = _solve_seconds(tree, deck, tmp / f"dc3_{name}_solve.h5")
            b = best.setdefault(name, {})
            for k, v in (("whole", w), ("whole CPU", r.cpu), ("run", _run_seconds(r.stderr)),
                         ("imports", _import_total(ri.stderr)), ("solve", sv),
                         ("solve CPU", sc), ("first", fv), ("first CPU", fc)):
                b[k] = min(b.get(k, np.inf), v)
    for name, b in best.items():
        print(f"{name:>9}: whole process {b['whole']:.3f} s (CPU {b['whole CPU']:.3f} s), "
              f"of which the run (solve and write, as the CLI reports it) {b['run']:.3f} s "
              f"and imports {b['imports']:.3f} s; "
              f"solving alone (in run_job, second run in one process) {b['solve']:.3f} s, CPU "
              f"{b['solve CPU']:.3f} s; first run in a fresh process (what the CLI pays) "
              f"{b['first']:.3f} s, CPU {b['first CPU']:.3f} s (best of {rounds})")
    cur = best.get("current")
    if cur:
        print(f"  against the goals: solving {cur['solve'] / DC3_SOLVE_GOAL:.2f} x (CPU "
              f"{cur['solve CPU'] / DC3_SOLVE_GOAL:.2f} x) the "
              f"{DC3_SOLVE_GOAL} s goal, whole process {cur['whole'] / DC3_WHOLE_GOAL:.2f} x the "
              f"{DC3_WHOLE_GOAL} s goal")
        if "baseline" in best:
            base = best["baseline"]
            print("  baseline / current: " + ", ".join(
                f"{k} {base[k] / cur[k]:.2f}" for k in ("whole", "whole CPU", "run", "imports",
                                                         "solve", "solve CPU", "first",
                                                         "first CPU")))
    print(f"({_load()})")


def _sweep_deck(tmp: Path, method: str, tree: Path = ROOT, control: str = "open-loop") -> Path:
    """The sweep cut from ``tree``'s own decks/gta_cs25.yaml (its deck language may differ).

    ``control``: the one control law of the sweep (open-loop, or eq48: the closed loop).
    """
    text = (tree / "decks" / "gta_cs25.yaml").read_text()
    for old, new in (("altitude_ft: [0, 5000, 10000, 15000, 20000, 25000, 30000, 35000]",
                      "altitude_ft: [0]"),
                     ("eas_kt: [150, 175, 200, 225, 250]", "eas_kt: [150, 250]"),
                     ("control: [open-loop, eq48, eq48-half]", f"control: [{control}]"),
                     ("solver:\n", f"solver:\n  method: {method}\n")):
        text = text.replace(old, new)
    head, _, tail = text.partition("  - kind: continuous")
    text = head + "solver:" + tail.partition("solver:")[2]  # discrete gusts only
    folder = tmp / f"sweep-{abs(hash(str(tree)))}"
    (folder / "include").mkdir(parents=True, exist_ok=True)
    for sub in ("", "include"):  # whatever the deck includes, where that tree keeps it
        for f in (tree / "decks" / sub).glob("*.yaml"):
            (folder / sub / f.name).write_text(f.read_text())
    deck = folder / (f"sweep_{method}.yaml" if control == "open-loop" else
                     f"sweep_{method}_{control}.yaml")
    deck.write_text(text)
    return deck


def section_state_space(trees: dict, tmp: Path, rounds: int):
    for control in ("open-loop", "eq48"):
        _section_state_space(trees, tmp, rounds, control)


def _section_state_space(trees: dict, tmp: Path, rounds: int, control: str):
    loop = "open loop" if control == "open-loop" else f"closed loop {control}"
    print(f"\n== 5. state space against the frequency domain, one CS-25 sweep (GTA {loop}, "
          "sea level, 2 speeds, 45 gradients up and down: 180 cases), -j1 ==")
    tag = "" if control == "open-loop" else f"_{control}"
    times: dict = {}
    cpu: dict = {}
    cpu1: dict = {}  # the first run's, rational fit included
    whole: dict = {}  # the CLI process's own CPU (user + system), imports and set-up included
    # the state-space modules' bytecode: the shared warm-up's deck imports none of them, and
    # an installed package has them compiled, so no timed run may compile them (0.05-0.09 s
    # of CPU in the first one otherwise, measured 2026-12-18)
    for name, tree in trees.items():
        _cli(tree, "run", _sweep_deck(tmp, "state-space", tree, control), "-o",
             tmp / f"sw_{name}_warm{tag}.h5",
             "-j", "1", "--overwrite", "-q")
    for _ in range(rounds):
        for name, tree in trees.items():
            for method in ("frequency-domain", "state-space"):
                deck = _sweep_deck(tmp, method, tree, control)
                w, r = _cli(tree, "run", deck, "-o", tmp / f"sw_{name}_{method}{tag}.h5", "-j", "1",
                            "--overwrite")
                if r.returncode not in (0, 3):
                    print(f"{name} {method}: failed: {r.stderr.strip()[-300:]}")
                    continue
                times.setdefault((name, method), []).append(_run_seconds(r.stderr))
                whole.setdefault((name, method), []).append(r.cpu)
                _, c, _, c1 = _solve_seconds(tree, deck, tmp / f"sw_{name}_{method}_cpu{tag}.h5")
                cpu.setdefault((name, method), []).append(c)
                cpu1.setdefault((name, method), []).append(c1)
    ratio = {}
    for name in trees:
        fd, ss = times.get((name, "frequency-domain")), times.get((name, "state-space"))
        if fd and ss:
            ratio[name] = min(ss) / min(fd)
            cf, cs = min(cpu[(name, "frequency-domain")]), min(cpu[(name, "state-space")])
            cf1, cs1 = (min(cpu1[(name, "frequency-domain")]),
                        min(cpu1[(name, "state-space")]))
            print(f"{name:>9}: frequency domain {min(fd):.2f} s, state space {min(ss):.2f} s "
                  f"(runs as the CLI reports them, best of {len(fd)}): state space / frequency "
                  f"domain = {ratio[name]:.1f} (goal {SS_FD_GOAL:g}); CPU in run_job, first run "
                  f"in a process (rational fit included) {cf1:.2f} s / {cs1:.2f} s = "
                  f"{cs1 / cf1:.1f}, second run (fit cached) {cf:.2f} s / {cs:.2f} s = "
                  f"{cs / cf:.1f}; state space, first less second run (the rational fit and "
                  f"other first-use costs) {cs1 - cs:.2f} s")
            wf, ws = min(whole[(name, "frequency-domain")]), min(whole[(name, "state-space")])
            # (what nothing can move outside the reported time: imports, set-up, exit)
            print(f"{'':>9}  whole CLI process CPU (user + system, best of {len(fd)}): "
                  f"{wf:.2f} s / {ws:.2f} s = {ws / wf:.2f}")
    if "current" in ratio and "baseline" in ratio:
        ss_c = min(times[("current", "state-space")])
        ss_b = min(times[("baseline", "state-space")])
        cpu_b, cpu_c = min(cpu[("baseline", "state-space")]), min(cpu[("current", "state-space")])
        print(f"  state space, baseline / current: {ss_b / ss_c:.2f} (CPU in run_job "
              f"{cpu_b / cpu_c:.2f})")
    print("what bounds it (current code, CPU by stage):")
    _state_space_stages(ROOT, _sweep_deck(tmp, "state-space", ROOT, control),
                        tmp / f"sw_stages{tag}.h5")
    # the identity that matters: the modal evaluation (driven steps by FFT convolution, then
    # the free response, quiet blocks left out) against the dense recursion, same model and fit
    r = subprocess.run([sys.executable, "-c", _DENSE_RUN,
                        str(_sweep_deck(tmp, "state-space", ROOT, control)),
                        str(tmp / f"sw_dense{tag}.h5")], capture_output=True, text=True,
                       env=_env(ROOT), cwd=tmp)
    if r.returncode == 0 and (tmp / f"sw_current_state-space{tag}.h5").exists():
        print("state-space results, modal evaluation (convolution, free response) against the "
              "dense recursion, current code: "
              + _compare(tmp / f"sw_current_state-space{tag}.h5", tmp / f"sw_dense{tag}.h5"))
    else:
        print(f"dense recursion run failed: {r.stderr.strip()[-300:]}")
    if "baseline" in trees and (tmp / f"sw_baseline_state-space{tag}.h5").exists():
        print("state-space results, current against baseline (its own model and fit): "
              + _compare(tmp / f"sw_current_state-space{tag}.h5",
                         tmp / f"sw_baseline_state-space{tag}.h5"))
    print(f"({_load()})")


_SS_STAGES = """
import sys, time
from pathlib import Path
from gustloads.threads import one_blas_thread
one_blas_thread()
import gustloads.modal as modal
import gustloads.rfa as rfa
import gustloads.statespace as ss
import gustloads.runner.pipeline as pipeline
from gustloads.deck import load_deck
acc = {}
inside = set()
def timed(mod, name, key):
    f = getattr(mod, name)
    def w(*a, **k):
        if key in inside:  # a timed function calling another of its stage: counted once
            return f(*a, **k)
        inside.add(key)
        c = time.process_time()
        try:
            return f(*a, **k)
        finally:
            inside.discard(key)
            acc[key] = acc.get(key, 0.0) + time.process_time() - c
    setattr(mod, name, w)
trials = [0]
call = rfa._RogerObjective.__call__
def counted(self, b):
    trials[0] += 1
    return call(self, b)
rfa._RogerObjective.__call__ = counted
timed(rfa, "_optimize_lags", "lag optimisation (Nelder-Mead)")
timed(rfa, "fit_model", "rational fit")
timed(pipeline, "run_job", "run_job")
for name, key in (("_convolved_outputs", "driven steps (FFT convolution)"),
                  ("impulse_response", "impulse responses"), ("state_at", "state after the drive"),
                  ("free_response", "free response"), ("peaks", "peak search"),
                  ("_extremes", "peak search"), ("_search", "peak search"),
                  ("_refined", "peak search"), ("_tails", "tail ratios"),
                  ("discretize_foh", "discretisation and modal data"),
                  ("modal_recursion", "discretisation and modal data"),
                  ("block_powers", "cluster blocks' output powers"),
                  ("check_stable", "stability check"), ("_run_batch", "batches"),
                  ("_discrete_batch_run", "batches with their inputs")):
    if hasattr(ss, name):
        timed(ss, name, key)
deck = Path(sys.argv[1])
for run in range(2):
    acc.clear()
    trials[0] = 0
    pipeline.run_deck(load_deck(deck), sys.argv[2], deck_file=deck, processes=1, overwrite=True)
    print(run, trials[0], repr(acc))
"""


def _state_space_stages(tree: Path, deck: Path, out: Path) -> None:
    """Print the CPU of the state-space run's stages in ``run_job`` (first and second run)."""
    r = subprocess.run([sys.executable, "-c", _SS_STAGES, str(deck), str(out)],
                       capture_output=True, text=True, env=_env(tree), cwd=deck.parent)
    lines = [ln for ln in r.stdout.splitlines() if ln[:2] in ("0 ", "1 ")]
    if r.returncode or len(lines) != 2:
        print(f"stage timing failed: {r.stderr.strip()[-300:]}")
        return
    for ln in lines:
        run, trials, acc = ln.split(" ", 2)
        acc = ast.literal_eval(acc)
        total = acc.pop("run_job", float("nan"))
        batches = acc.pop("batches with their inputs", 0.0)
        inner = acc.pop("batches", 0.0)
        fit = acc.pop("rational fit", 0.0)
        nm = acc.pop("lag optimisation (Nelder-Mead)", 0.0)
        stable = acc.pop("stability check", 0.0)
        named = sum(acc.values())  # each inside _run_batch
        parts = ", ".join(f"{k} {v:.3f}" for k, v in acc.items())
        print(f"  {'first' if run == '0' else 'second'} run, CPU in run_job {total:.3f} s: "
              f"rational fit {fit:.3f} s (its lag optimisation {nm:.3f} s, {trials} trials); "
              f"batches {batches:.3f} s (inputs {batches - inner:.3f} s; {parts}; the rest of the "
              f"batches {inner - named:.3f} s); stability check {stable:.3f} s; the rest of "
              f"run_job {total - fit - batches - stable:.3f} s")


_DENSE_RUN = """
import sys
from pathlib import Path
import gustloads.statespace as statespace
import gustloads.runner.pipeline as pipeline
from gustloads.deck import load_deck
statespace.modal_recursion = lambda *a, **k: None  # every step dense, every sample computed
deck = Path(sys.argv[1])
pipeline.run_deck(load_deck(deck), sys.argv[2], deck_file=deck, processes=1, overwrite=True)
"""


def section_timeline(tmp: Path, rounds: int):
    """The -j2 run's time stamps (gustloads.timeline), parent and workers, per round."""
    from gustloads.timeline import TIMELINE_ENV, read

    print("\n== 6. timeline of the current -j2 run of decks/gta_cs25.yaml (GUSTLOADS_TIMELINE) ==")
    for k in range(rounds):
        path = tmp / f"timeline{k}.jsonl"
        env = {**_env(ROOT), TIMELINE_ENV: str(path)}
        t0 = time.monotonic()  # the one clock of every process (CLOCK_MONOTONIC)
        r = subprocess.run([sys.executable, "-m", "gustloads.cli", "run",
                            str(ROOT / "decks" / "gta_cs25.yaml"), "-o", str(tmp / "tl.h5"),
                            "-j", "2", "-q", "--overwrite"], capture_output=True, text=True,
                           env=env, cwd=ROOT)
        wall = time.monotonic() - t0
        if r.returncode not in (0, 3):
            print(f"failed: {r.stderr.strip()[-300:]}")
            return
        _print_timeline(read(path), t0, wall)
    print(f"({_load()})")


def _print_timeline(ev: list, t0: float, wall: float) -> None:
    parent = ev[0]["pid"]
    mine = [e for e in ev if e["pid"] == parent]
    print(f"whole process {wall:.3f} s wall (launch = 0); the parent's phases, wall s from "
          f"launch and CPU s of the phase:")
    prev = None
    for e in mine:
        if e["event"] in ("batch received", "batch written", "task submitted"):
            continue
        cpu = e["cpu"] - (prev["cpu"] if prev else 0.0)
        print(f"  {e['t'] - t0:7.3f}  {e['event']:<22} CPU {cpu:6.3f}"
              + ("  (the interpreter and imports)" if prev is None else ""))
        prev = e
    rec = [e for e in mine if e["event"] == "batch received"]
    wr = [e for e in mine if e["event"] == "batch written"]
    if rec:
        w_wall = sum(b["t"] - a["t"] for a, b in zip(rec, wr))
        w_cpu = sum(b["cpu"] - a["cpu"] for a, b in zip(rec, wr))
        w_main = sum(b.get("tcpu", 0.0) - a.get("tcpu", 0.0) for a, b in zip(rec, wr))
        print(f"  batches: {len(rec)}, first received {rec[0]['t'] - t0:.3f}, last written "
              f"{wr[-1]['t'] - t0:.3f}; writing them {w_wall:.3f} s wall, {w_cpu:.3f} s CPU "
              f"({w_main:.3f} s of it the main thread's)")
    phase = {e["event"]: e for e in mine}
    if "writer open" in phase and "finishing" in phase and "tcpu" in phase["finishing"]:
        a, b = phase["writer open"], phase["finishing"]
        print(f"  the parent's CPU from the writer open to finishing: {b['cpu'] - a['cpu']:.3f} s "
              f"in all its threads, {b['tcpu'] - a['tcpu']:.3f} s in the main thread")
    server = next((e for e in ev if e["event"] == "fork server preloaded"), None)
    if server is not None:
        print(f"  fork server: preloaded at {server['t'] - t0:.3f} (CPU {server['cpu']:.3f} s)")
    end = next((e["t"] for e in mine if e["event"] == "finished"), ev[-1]["t"])
    tasks: dict = {}
    for e in ev:
        if e["pid"] != parent and e["event"] in ("worker ready", "task start", "task end"):
            tasks.setdefault(e["pid"], []).append(e)
    last_end = 0.0
    for pid, es in sorted(tasks.items()):
        ready = next((e["t"] for e in es if e["event"] == "worker ready"), None)
        st = [e["t"] for e in es if e["event"] == "task start"]
        en = [e["t"] for e in es if e["event"] == "task end"]
        if not st or not en:
            continue
        busy = sum(b - a for a, b in zip(st, en))
        last_end = max(last_end, en[-1])
        print(f"  worker {pid}: ready {(ready or st[0]) - t0:.3f}, first task {st[0] - t0:.3f}, "
              f"last task end {en[-1] - t0:.3f}; {len(st)} tasks busy {busy:.3f} s; waits: "
              f"before the first {st[0] - (ready or st[0]):.3f}, between tasks "
              f"{en[-1] - st[0] - busy:.3f}, after the last until the parent finished "
              f"{end - en[-1]:.3f}; CPU {es[-1]['cpu']:.3f} s")
    if last_end:
        print(f"  the parent after the last task: {end - last_end:.3f} s (last results, finish), "
              f"then {wall - (end - t0):.3f} s to the process's end")
    # a task's wait between its submission and its start: none that starts at once means
    # a worker waited for work (the parent late to submit), not the queue for a worker
    sub = {e["first"]: e["t"] for e in mine if e["event"] == "task submitted"}
    starts = [(e["t"], e["first"]) for e in ev
              if e["pid"] != parent and e["event"] == "task start" and e.get("first") in sub]
    if starts:
        queued = sorted(t - sub[f] for t, f in starts)
        print(f"  tasks queued before they started: least {queued[0]:.3f} s, median "
              f"{queued[len(queued) // 2]:.3f} s ({len(queued)} tasks)")
        # each wait of a worker between two tasks: for a task submitted only after the
        # previous one ended (the worker starved), or one queued already (hand-over, or
        # the worker's core taken by another process)
        starved = handover = 0.0
        for es in tasks.values():
            last = None
            for e in es:
                if e["event"] == "task end":
                    last = e["t"]
                elif e["event"] == "task start" and last is not None:
                    s_at = sub.get(e.get("first"))
                    late = 0.0 if s_at is None else max(0.0, min(e["t"], s_at) - last)
                    starved += late
                    handover += e["t"] - last - late
        print(f"  waits between tasks, both workers: {starved:.3f} s for tasks not yet "
              f"submitted (starved), {handover:.3f} s for tasks already queued")


SS_FD_GOAL = 3.0
"""Issue 19: state-space time within this factor of the frequency domain's."""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", action="append", default=None,
                    help=f"git revision to compare with (repeatable; default {BASELINE}, and "
                         f"{DAY_START} in sections 2 and 3's end-to-end run)")
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--sections", default="12345")
    a = ap.parse_args()
    print(f"issue 19 benchmarks, {os.cpu_count()} cores, {_load()}")
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        trees = {"current": ROOT}
        revs = a.baseline or [BASELINE]
        extra = {}
        if not a.no_baseline:
            trees["baseline"] = baseline_tree(revs[0], tmp)
            print(f"baseline: {revs[0]} (a git worktree in {tmp})")
            for rev in (revs[1:] if a.baseline else [DAY_START]):
                extra[f"baseline {rev}"] = baseline_tree(rev, tmp)
                print(f"baseline {rev}: a git worktree in {tmp} (section 2)")
        warm_bytecode({**trees, **extra}, tmp)
        try:
            if "1" in a.sections:
                section_startup(trees, tmp)
            if "2" in a.sections:
                section_deck({**trees, **extra}, tmp, a.rounds)
            if "3" in a.sections:
                section_stages()
            if "4" in a.sections:
                section_dc3(trees, tmp, a.rounds)
            if "5" in a.sections:
                section_state_space(trees, tmp, a.rounds)
            if "6" in a.sections:
                section_timeline(tmp, a.rounds)
        finally:
            for name, tree in {**trees, **extra}.items():
                if name != "current":
                    subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                    str(tree)], capture_output=True)


if __name__ == "__main__":
    main()
