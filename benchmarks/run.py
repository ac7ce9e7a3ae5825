"""gustloads benchmarks: print figures, assert nothing (``make bench``).

Sections:
  1. the built-in GTA CS-25 deck end to end at -j1 and -j2 (cases/s, wall, peak memory, FRFs);
  2. per-stage times on a synthetic model of DLR Loads Kernel's reference size
     (25 modes, 1056 boxes, 8 k, 1001 frequencies), each beside its arithmetic floor
     measured in the same run (a bare numpy operation of the same sizes), and the
     one-case and 8-gradient-sweep totals;
  3. scaling series against frequencies, modes, boxes and cases, with fitted exponents.

Ratios measured within one run are the figures that count on a shared machine.
Usage: python benchmarks/run.py [--quick] [--skip-deck]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import proctree  # noqa: E402  (benchmarks/, this script's folder)

from gustloads.threads import one_blas_thread  # noqa: E402

one_blas_thread()  # before numpy loads

import numpy as np  # noqa: E402

from gustloads import solver  # noqa: E402
from gustloads.aero import box_gust_column, box_gust_columns, interpolation_weights  # noqa: E402
from gustloads.builtin.synthetic import PRESET_LOADS_KERNEL, synthetic_model  # noqa: E402
from gustloads.deck import load_deck  # noqa: E402
from gustloads.gusts import dryden_psd, one_minus_cosine_transform  # noqa: E402
from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings  # noqa: E402
from gustloads.solver import (  # noqa: E402
    discrete_responses,
    frequency_response,
    inverse_transform,
    open_loop_plant,
    solve_batched,
    solve_with_condition,
    stability,
)
from gustloads.stats import peaks, turbulence_stats  # noqa: E402

LOADS_KERNEL_S_PER_CASE = 15.0
"""Quoted in the performance issue for DLR Loads Kernel on this machine (not re-measured)."""


def best(fn, repeat=3):
    """Best wall time of ``repeat`` calls, s."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def section_deck(quick: bool, pairs: int = 3):
    """-j1 once, then ``pairs`` back-to-back (-j2, dask-local -j2) runs, each pair's ratio
    printed: on a shared machine a single ratio can be off by 30 % either way."""
    print("== 1. GTA CS-25 deck end to end ==")
    deck = ROOT / "decks" / "gta_cs25.yaml"
    if quick:
        text = deck.read_text().replace(
            "altitude_ft: [0, 5000, 10000, 15000, 20000, 25000, 30000, 35000]",
            "altitude_ft: [0, 20000]")
        tmp = Path(tempfile.mkdtemp())
        for f in ("include/gta_controls.yaml",):
            (tmp / f).parent.mkdir(exist_ok=True)
            (tmp / f).write_text((ROOT / "decks" / f).read_text())
        deck = tmp / "gta_cs25_quick.yaml"
        deck.write_text(text)
    t = time.perf_counter()
    d = load_deck(deck)
    t_expand = time.perf_counter() - t
    print(f"deck: {deck.name}, {len(d.cases)} cases, expansion {t_expand:.2f} s")
    from gustloads.results import read_results

    arrays: dict = {}
    same = True
    ratios, j2_rate = [], None
    dask = ["--executor", "dask-local"]
    runs = [("-j1", 1, [])] + [run for _ in range(pairs)
                               for run in (("-j2", 2, []), ("dask-local -j2", 2, dask))]
    for label, j, extra in runs:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "out.h5"
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                                str(out), "-j", str(j), "-q", *extra], capture_output=True,
                               text=True, env=proctree.tree_env(ROOT), cwd=ROOT)
            wall = time.perf_counter() - t
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
            rss = after.ru_maxrss / 1024
            if r.returncode not in (0, 3):
                print(f"{label}: failed: {r.stderr.strip()}")
                j2_rate = None
                continue
            res = read_results(out)
            n_frf = int(np.sum(res.cases["n_frf"]))
            n = res.n_cases
            if label == "-j2":
                j2_rate = n / wall
            elif extra and j2_rate:
                ratios.append(n / wall / j2_rate)
            got = {k: np.array(v) for k, v in res.results.items()}
            ref = arrays.setdefault("-j2" if j == 2 else label, got)
            same = same and all(np.array_equal(ref[k], got[k], equal_nan=True) for k in ref)
            print(f"{label}: wall {wall:7.2f} s, {n / wall:8.1f} cases/s, CPU {cpu:6.2f} s "
                  f"(all processes; wall ~ CPU / j on idle cores), peak RSS (largest "
                  f"process) {rss:6.0f} MiB, {n_frf} FRF evaluations "
                  f"({n / max(n_frf, 1):.1f} cases per FRF)")
    if ratios:
        print(f"dask-local -j2 / process -j2 throughput (wall, cluster start included), each "
              f"pair: {', '.join(f'{r:.2f}' for r in ratios)}; median {np.median(ratios):.2f}; "
              f"identical arrays in every -j2 and dask run: {same}")


def best_of(fns: dict, repeat: int = 5) -> dict:
    """Best wall time of each callable, s, measured round-robin (load hits all alike)."""
    out = {k: float("inf") for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            t = time.perf_counter()
            fn()
            out[k] = min(out[k], time.perf_counter() - t)
    return out


def section_stages():
    print("\n== 2. stages at Loads Kernel's size (25 modes, 1056 boxes, 8 k, 1001 f) ==")
    from scipy import fft as sfft

    from gustloads.aero import interpolate_aero

    p = PRESET_LOADS_KERNEL
    m = synthetic_model(**p)
    aero = m.aero[0]
    st = m.structure
    n, nk, nj = st.n, aero.k.size, aero.x_j.size
    V = 50.0
    fl = FlightCondition(0.1, V, 0.3)
    nf = 1001
    omega = np.linspace(0.0, aero.k[-1] * V, nf)
    k = omega / V
    w = interpolation_weights(aero.k, k, "spline")
    # the floors' operands, contiguous: what a bare implementation would multiply
    re_hh = np.ascontiguousarray(aero.Q_hh.real.reshape(nk, -1))
    im_hh = np.ascontiguousarray(aero.Q_hh.imag.reshape(nk, -1))
    rows_g = np.ascontiguousarray(np.concatenate([aero.Q_hj[0], aero.Q_yj[0]]))
    phi = np.exp(-1j * np.outer(aero.x_j, k))
    ia = interpolate_aero(aero, k, L=1.0, x0=0.0, extrapolation="hold")
    Zn = solver.dynamic_stiffness(st.M_hh, st.B_hh, st.K_hh, ia.Q_hh, omega, fl.q_pa)
    rhs_n = -(fl.q_pa / V) * ia.Q_hG
    Z2, rhs2 = open_loop_plant(m).assemble_matrices(m, ia, omega, fl.q_pa, V)
    frf = frequency_response(m, fl, omega, extrapolation="hold")
    W = one_minus_cosine_transform(omega, 10.0, 1.0, V)
    Y = frf.H * W[:, None]
    T = 2 * np.pi / (omega[1] - omega[0])
    tt, y = inverse_transform(omega, Y, -1.0, T)
    nt = sfft.next_fast_len(2 * nf * 8, real=True)
    # a 1-cos sweep on exactly this grid: 1001 frequencies, fixed window
    fmax = aero.k[-1] * V / (2 * np.pi)
    sweep = SolverSettings(extrapolation="hold", fmax_hz=fmax, time_window_s=(nf - 0.5) / fmax)
    grads = list(np.geomspace(9.0, 107.0, 8))  # CS-25: 30 ft to 350 ft

    def one_case():
        stability(m, fl)
        discrete_responses(m, fl, [DiscreteGust(grads[3], 1.0)], sweep)

    def sweep8():
        stability(m, fl)
        discrete_responses(m, fl, [DiscreteGust(h, 1.0) for h in grads], sweep)

    t = best_of({
        "weights": lambda: interpolation_weights(aero.k, k, "spline"),
        "Q_hh": lambda: w.apply(aero.Q_hh),
        "floor_q": lambda: (w.re @ re_hh, w.im @ im_hh),
        "gust": lambda: box_gust_column(w, aero.Q_hj, aero.x_j, aero.n_z, 0.0, 1.0),
        "gust_both": lambda: box_gust_columns(w, (aero.Q_hj, aero.Q_yj), aero.x_j, aero.n_z,
                                              0.0, 1.0),
        "floor_g1": lambda: rows_g[:n] @ phi,
        "floor_g": lambda: rows_g @ phi,
        "solve": lambda: solve_batched(Zn.copy(), rhs_n),
        "floor_s": lambda: np.linalg.solve(Zn, rhs_n[..., None]),
        "solve_2n": lambda: solve_with_condition(Z2, rhs2),
        "frf": lambda: frequency_response(m, fl, omega, extrapolation="hold"),
        "stab": lambda: stability(m, fl),
        "ifft": lambda: inverse_transform(omega, Y, -1.0, T),
        "floor_ifft": lambda: sfft.irfft(Y, n=nt, axis=0),
        "stats": lambda: (peaks(tt, y),
                          turbulence_stats(omega, frf.H, dryden_psd(omega, 1.0, 762.0, V))),
        "one_case": one_case,
        "sweep8": sweep8,
    })
    floor_frf = t["floor_s"] + t["floor_g"] + t["floor_q"]
    rows = [
        ("interpolation (weights + Q_hh)", t["weights"] + t["Q_hh"], t["floor_q"]),
        ("gust column Q_hG", t["gust"], t["floor_g1"]),
        ("gust columns Q_hG and Q_yG (as in the FRF)", t["gust_both"], t["floor_g"]),
        ("solve n x n, condition estimate", t["solve"], t["floor_s"]),
        ("  (the former 2n x 2n solve + gecon loop)", t["solve_2n"], t["floor_s"]),
        ("whole FRF (interp + gust + solve + outputs)", t["frf"], floor_frf),
        ("stability count (Nyquist on det)", t["stab"], float("nan")),
        ("inverse FFT (8x oversampled)", t["ifft"], t["floor_ifft"]),
        ("statistics (peaks + rms/N0)", t["stats"], float("nan")),
    ]

    from gustloads.jobs import Case, CaseResult
    from gustloads.results import ResultsWriter

    ny = frf.H.shape[1]
    ncase = 10000
    cases = [Case(index=i, id=f"c{i}", model="m", flight=fl,
                  gust=DiscreteGust(10.0, 1.0)) for i in range(ncase)]
    res = [CaseResult(index=i, status="ok", peak_max=np.ones(ny), peak_min=np.ones(ny),
                      t_peak_max=np.ones(ny), t_peak_min=np.ones(ny)) for i in range(ncase)]

    def write():
        with tempfile.TemporaryDirectory() as tmp:
            with ResultsWriter(Path(tmp) / "o.h5", cases=cases, output_names=[f"y{i}" for i in
                                                                             range(ny)],
                               output_units=["-"] * ny, deck_sha256="0", deck_text="",
                               deck_file="", model_name="m", model_sha256="0",
                               generated_by="bench") as wr:
                for s in range(0, ncase, 100):
                    wr.write(res[s:s + 100])

    t_h5 = best(write, repeat=1)
    rows.append((f"HDF5 write, {ncase} cases in batches of 100", t_h5, float("nan")))
    print(f"{'stage':<48} {'time s':>9} {'floor s':>9} {'ratio':>7}")
    for name, t_, fl_ in rows:
        ratio = t_ / fl_ if fl_ == fl_ else float("nan")
        print(f"{name:<48} {t_:9.4f} {fl_:9.4f} {ratio:7.1f}")
    print(f"floors: interpolation = W_re @ Re Q_hh and W_im @ Im Q_hh ({nf + 2} x {nk} times "
          f"{nk} x {n * n}, real); gust = one complex product ({n} or {n + p['n_outputs']}) x "
          f"{nj} times {nj} x {nf} with the phases given; solve = numpy.linalg.solve on the "
          f"{nf + 2} x {n} x {n} reduced systems, one right-hand side, no condition estimate; "
          f"FRF = solve + gust (both) + interpolation floors")
    # a full case at that size: one FRF, one stability check, one transform
    per_case = t["frf"] + t["stab"] + t["ifft"]
    print(f"one discrete case from scratch (FRF + stability + transform): {per_case:.3f} s as "
          f"the sum of the stages; {t['one_case']:.3f} s measured end to end "
          f"(stability + discrete_responses, {nf} frequencies) "
          f"(Loads Kernel, quoted: {LOADS_KERNEL_S_PER_CASE:.0f} s, "
          f"ratio {LOADS_KERNEL_S_PER_CASE / t['one_case']:.0f}x)")
    print(f"8-gradient 1-cos sweep at one flight condition (stability + 1 shared FRF + 8 "
          f"transforms): {t['sweep8']:.3f} s")
    for per in (10, 40, 90):
        pc = (t["frf"] + t["stab"]) / per + t["ifft"]
        print(f"  with {per} gusts sharing the FRF: {pc:.4f} s per case "
              f"({LOADS_KERNEL_S_PER_CASE / pc:.0f}x)")


def fit(xs, ts):
    return float(np.polyfit(np.log(xs), np.log(ts), 1)[0])


def section_scaling():
    from gustloads.aero import interpolate_aero

    print("\n== 3. scaling series ==")
    V = 50.0
    fl = FlightCondition(0.1, V, 0.3)
    base = dict(n_modes=15, n_boxes=400, n_k=8, n_outputs=5)

    def frf_time(nf=1001, **kw):
        m = synthetic_model(**{**base, **kw})
        om = np.linspace(0.0, m.aero[0].k[-1] * V, nf)
        frequency_response(m, fl, om, extrapolation="hold")
        return best(lambda: frequency_response(m, fl, om, extrapolation="hold"), repeat=3)

    def affine(xs, ts, unit, at):
        """t = a + b x fitted with relative residuals: the fixed cost a of a call beside the
        marginal cost b, their shares at the ends of the series, and the worst misfit."""
        xs, ts = np.asarray(xs, float), np.asarray(ts, float)
        b, a = np.polyfit(xs, ts, 1, w=1 / ts)
        err = float(np.max(np.abs((a + b * xs) / ts - 1)))
        per = f"{b * 1e6:.3f} us" if b < 1e-3 else f"{b * 1e3:.3f} ms"
        if a <= err * ts[0]:
            why = "within the misfit" if a >= -err * ts[0] else "slightly superlinear"
            return (f"t = a + b {at}: a = {a * 1e3:.2f} ms (no fixed cost, {why}), b = {per} "
                    f"per {unit}; worst misfit {err:.1%}")
        shares = ", ".join(f"{a / (a + b * x):.0%} at {x:.0f}" for x in (xs[0], xs[-1]))
        return (f"t = a + b {at}: a = {a * 1e3:.2f} ms fixed, b = {per} per {unit} "
                f"(fixed share {shares}; worst misfit {err:.1%})")

    for label, key, values in (("modes", "n_modes", (8, 16, 32, 64)),
                               ("boxes", "n_boxes", (250, 500, 1000, 2000))):
        ts = [frf_time(**{key: v}) for v in values]
        series = ", ".join(f"{v}: {t:.3f} s" for v, t in zip(values, ts))
        last = np.log(ts[-1] / ts[-2]) / np.log(values[-1] / values[-2])
        print(f"FRF vs {label:<11} {series}  -> exponent {fit(values, ts):.2f} "
              f"(last doubling {last:.2f})")
    # frequencies: the FRF and its parts, the solve (linear) and the gust columns (phases at
    # a number of Chebyshev points set by the k span, not by the grid, then linear in the
    # queries), over the short grids and over 1001..16001 frequencies (real decks: long
    # windows), where the per-frequency cost dominates; the affine fit separates the two.
    # Round-robin best of 5 over each series (load hits every point alike).
    m = synthetic_model(**base)
    a = m.aero[0]
    for nfs in ((500, 1000, 2000, 4000), (1001, 2001, 4001, 8001, 16001)):
        fns: dict = {}
        for nf in nfs:
            om = np.linspace(0.0, a.k[-1] * V, nf)
            ia = interpolate_aero(a, om / V, L=1.0, x0=0.0, extrapolation="hold")
            Zn = solver.dynamic_stiffness(m.structure.M_hh, m.structure.B_hh, m.structure.K_hh,
                                          ia.Q_hh, om, fl.q_pa)
            w = interpolation_weights(a.k, om / V, "spline", "hold")
            fns["FRF", nf] = lambda om=om: frequency_response(m, fl, om, extrapolation="hold")
            fns["n x n solve", nf] = lambda Zn=Zn, b=ia.Q_hG: solve_batched(Zn.copy(), b)
            fns["gust columns", nf] = lambda w=w: box_gust_columns(
                w, (a.Q_hj, a.Q_yj), a.x_j, a.n_z, 0.0, 1.0)
        t = best_of(fns, repeat=5)
        for part in ("FRF", "n x n solve", "gust columns"):
            ts = [t[part, nf] for nf in nfs]
            series = ", ".join(f"{v}: {x:.4f} s" for v, x in zip(nfs, ts))
            name = "FRF vs frequencies" if part == "FRF" else f"  {part:<16}"
            print(f"{name} {series}  -> exponent {fit(nfs, ts):.2f}")
            print(f"{'':<21}{affine(nfs, ts, 'frequency', 'n_f')}")
    # cases: a batch grows by flight conditions of 8 gusts each (one group per condition:
    # its stability check, one discrete FRF and 8 transforms), as a certification deck
    # does; on the built-in GTA (stable open loop; the synthetic models are not)
    from gustloads.builtin import load_builtin
    from gustloads.jobs import Case
    from gustloads.runner import run_cases

    gta = load_builtin("gta")
    st = SolverSettings(extrapolation="hold")
    grads = np.geomspace(9.0, 107.0, 8)

    def batch(n_cond):
        speeds = np.linspace(60.0, 140.0, n_cond)
        cases = [Case(index=i * 8 + j, id=f"c{i}-{j}", model="gta",
                      flight=FlightCondition(0.3, float(v), 1.225),
                      gust=DiscreteGust(float(h), 1.0), solver=st)
                 for i, v in enumerate(speeds) for j, h in enumerate(grads)]

        def go():
            res = [r for rs in run_cases(cases, model_loader=_Loader(gta)) for r in rs]
            assert all(r.status == "ok" for r in res), {r.status for r in res}

        return go

    counts = (1, 4, 16, 64)
    ts = [best(batch(c), repeat=2) for c in counts]
    series = ", ".join(f"{8 * c}: {t:.3f} s" for c, t in zip(counts, ts))
    print(f"batch vs cases      {series}  -> exponent {fit([8 * c for c in counts], ts):.2f} "
          f"(GTA, groups of 8 gusts, one flight condition each)")
    print(f"{'':<21}{affine([8 * c for c in counts], ts, 'case', 'n_cases')}")
    m = synthetic_model(**base)
    ts = []
    counts = (1, 4, 16, 64)
    fixed = SolverSettings(extrapolation="hold", time_window_s=12.0)
    for c in counts:
        gusts = [DiscreteGust(h, 1.0) for h in np.linspace(9.0, 107.0, c)]
        ts.append(best(lambda g=gusts: discrete_responses(m, fl, g, fixed), repeat=2))
    series = ", ".join(f"{c}: {t:.3f} s" for c, t in zip(counts, ts))
    marg = [(ts[i + 1] - ts[i]) / (counts[i + 1] - counts[i]) for i in range(len(counts) - 1)]
    print(f"group vs gusts      {series}  -> marginal cost per gust "
          f"{np.median(marg) * 1e3:.1f} ms (one shared FRF, fixed 12 s window)")


class _Loader:
    """A model loader returning one in-memory model (the injection point of runner.run_cases)."""

    def __init__(self, model):
        self.model = model

    def __call__(self, ref):
        return self.model


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a smaller GTA deck")
    ap.add_argument("--skip-deck", action="store_true")
    a = ap.parse_args()
    print(f"gustloads benchmarks, numpy {np.__version__}, {os.cpu_count()} cores, "
          f"BLAS threads per process {os.environ.get('OPENBLAS_NUM_THREADS')}")
    if not a.skip_deck:
        section_deck(a.quick)
    section_stages()
    section_scaling()


if __name__ == "__main__":
    main()
