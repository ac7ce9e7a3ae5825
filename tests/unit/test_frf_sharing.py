"""Work a flight condition's control laws share: each frequency grid's aerodynamics once.

Bounds on work (interpolations and gust columns computed), never on time: the three
control laws of one GTA flight condition, open loop included, interpolate the
aerodynamics and build the gust columns of each frequency grid once, and their results
are the ones each law gets when solved alone.
"""

from pathlib import Path

import numpy as np
import pytest

import gustloads.aero as aero
import gustloads.runner.models as models
from gustloads.deck import parse_deck
from gustloads.runner import plan, run_job

ALONE_TOL = 1e-12
"""Peaks and rms of a law solved after the others against the same law solved alone
(relative to the largest |value| of the output): the shared arrays are the same numbers."""

DECKS = Path(__file__).resolve().parents[2] / "decks"
DECK = """format: gustloads-deck/1
model: builtin:gta
include: include/gta_controls.yaml
control_laws:
  eq48-half:
    actuators:
      - surfaces: [aileron]
        num: [1984401.7075]
        den: [1.0, 376.99111843, 47374.1011, 1984401.7075]
    sensors: [wingtip_acc]
    controller:
      transfer_function:
        num: [-0.15, -1.5, -6000.0]
        den: [1.0, 300.0, 60000.0, 4000000.0]
control: [open-loop, eq48, eq48-half]
flight: {mach: 0.3, tas_mps: 102.9, density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [20.0, 60.0], amplitude_mps: 10.0, direction: both}
  - {kind: continuous, spectrum: von-karman, scale_m: 762.0, sigma_mps: 10.0}
solver:
  extrapolation: hold
  psd_grid: {kind: log, fmin_hz: 0.001, fmax_hz: 50.0, n: 600}
"""


@pytest.fixture()
def fresh_caches(monkeypatch):
    """Empty per-process caches, so that the counts are this test's own."""
    monkeypatch.setattr(aero, "_INTERP_CACHE", {})
    monkeypatch.setattr(models, "_FAMILIES", {})


def _counting(monkeypatch):
    grids: list = []
    columns: list = []
    interp, cols = aero._interpolate_aero, aero.box_gust_columns

    def counted_interp(a, k, **kw):
        if kw["gust"] and np.size(k) > 8:  # a frequency grid (not the w -> 0 limit's points)
            grids.append(np.asarray(k).tobytes())
        return interp(a, k, **kw)

    def counted_cols(w, *args, **kw):
        if w.k.size > 8:
            columns.append(w.k.tobytes())
        return cols(w, *args, **kw)

    monkeypatch.setattr(aero, "_interpolate_aero", counted_interp)
    monkeypatch.setattr(aero, "box_gust_columns", counted_cols)
    return grids, columns


def test_control_laws_of_a_flight_condition_share_each_grids_aerodynamics(monkeypatch,
                                                                          fresh_caches):
    d = parse_deck(DECK, base_dir=DECKS)
    jobs = plan(d.cases, d.control_laws)
    assert [j.cases[0].control for j in jobs] == ["open-loop", "eq48", "eq48-half"]
    grids, columns = _counting(monkeypatch)
    together = [r for j in jobs for r in run_job(j)]
    assert all(r.status == "ok" for r in together)
    n_frf = sum(r.n_frf for r in together)
    assert n_frf >= 6  # a discrete and a continuous response per law
    # each grid once for the three laws (the discrete grid may have grown: then once each)
    assert len(grids) == len(set(grids)) and 2 <= len(grids) <= n_frf // 3
    assert len(columns) == len(grids)
    # the law solved alone (its own interpolation) gives the same loads
    models._FAMILIES.clear()
    aero._INTERP_CACHE.clear()
    alone = run_job(jobs[2])
    for a, b in zip(together[-len(alone):], alone):
        for f in ("peak_max", "peak_min", "rms"):
            x, y = getattr(a, f), getattr(b, f)
            ok = np.isfinite(y)
            scale = max(float(np.max(np.abs(y[ok]), initial=0.0)), 1e-300)
            assert np.max(np.abs(x[ok] - y[ok]), initial=0.0) <= ALONE_TOL * scale


def test_laws_that_split_a_two_half_model_get_one_family_object(fresh_caches):
    d = parse_deck(DECK, base_dir=DECKS)
    m = models.load_model("builtin:gta")
    fams = [models.solved_on(m, d.control_laws.get(c), [0.0])
            for c in ("open-loop", "eq48", "eq48-half")]
    assert fams[0] is not m and fams[0].meta["family"] == "symmetric"
    assert fams[1] is fams[0] and fams[2] is fams[0]
    # a lateral job gets the other family, one object too
    lat = models.solved_on(m, None, [90.0])
    assert lat.meta["family"] == "antisymmetric" and models.solved_on(m, None, [90.0]) is lat


LIVE_TOL = 1e-13
"""Gust columns of the live rows alone against the products over every row (relative to the
largest entry): the same sums, rounded in another blocking at most."""


def test_identically_zero_rows_are_left_out_of_the_gust_columns(fresh_caches):
    # the symmetric half of the GTA: its lateral outputs have no aerodynamic rows at all
    m = models.solved_on(models.load_model("builtin:gta"), None, [0.0])
    a = m.aero[0]
    dead = np.setdiff1d(np.arange(a.Q_yj.shape[1]), aero.live_rows(a.Q_yj))
    assert dead.size >= 6  # fin, fuselage lateral and cockpit lateral loads
    k = np.concatenate([[0.0], np.geomspace(1e-4, 2.9, 700)])
    ia = aero.interpolate_aero(a, k, L=m.reference_length, x0=6.9, extrapolation="hold")
    w = aero.interpolation_weights(a.k, k, "spline", "hold")
    every = aero.box_gust_columns(w, (a.Q_hj, a.Q_yj), a.x_j, a.n_z, 6.9, m.reference_length)
    assert np.all(ia.Q_yG[:, dead] == 0) and np.all(every[1][:, dead] == 0)
    for got, ref in ((ia.Q_hG, every[0]), (ia.Q_yG, every[1])):
        assert np.max(np.abs(got - ref)) <= LIVE_TOL * np.max(np.abs(ref))


def test_closed_loop_job_imports_no_scipy():
    """The GTA eq48 job (stability count, both responses) in a fresh interpreter."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(f"""\
        import sys
        from gustloads.deck import parse_deck
        from gustloads.runner import plan, run_job
        d = parse_deck({DECK!r}, base_dir={str(DECKS)!r})
        job = [j for j in plan(d.cases, d.control_laws) if j.cases[0].control == "eq48"][0]
        assert all(r.status == "ok" for r in run_job(job))
        print("scipy modules:" + ",".join(m for m in sys.modules if m.split(".")[0] == "scipy"))
        """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "scipy modules:", out.stdout


def test_balance_is_an_exact_similarity_that_evens_rows_and_columns():
    from gustloads.control import BALANCE_RADIX, StateSpace, _balance

    # the third-order actuator's companion form mixes 1 and a^3 (a = 2 pi 20)
    a = 2 * np.pi * 20.0
    A = StateSpace.from_tf([a**3], [1.0, 3 * a, 3 * a**2, a**3]).A
    d = _balance(A)
    e = np.log(d) / np.log(BALANCE_RADIX)
    assert np.all(e == np.round(e))  # powers of the radix: D^-1 A D is exact
    Ab = A / d[:, None] * d[None, :]
    off = Ab - np.diag(np.diag(Ab))
    r, c = np.abs(off).sum(axis=1), np.abs(off).sum(axis=0)
    live = (r > 0) & (c > 0)
    assert np.all(np.maximum(r[live] / c[live], c[live] / r[live]) <= BALANCE_RADIX**2)
    # a similarity: the same characteristic polynomial (a triple pole's eigenvalues
    # themselves are only good to eps^(1/3))
    np.testing.assert_allclose(np.poly(Ab), np.poly(A), rtol=1e-9)


def test_a_laws_closed_loop_is_assembled_once_and_gives_the_fresh_numbers(monkeypatch,
                                                                         fresh_caches):
    # the jobs of one law at every flight condition share its closed loop (run_job's
    # _closed_loop): a law unpickled anew (a worker's task) is a hit, another law is not,
    # and the loads are bitwise those of a freshly assembled system
    import pickle

    import gustloads.runner.solve_job as solve_job

    monkeypatch.setattr(solve_job, "_SYSTEMS", {})
    d = parse_deck(DECK, base_dir=DECKS)
    job = [j for j in plan(d.cases, d.control_laws) if j.cases[0].control == "eq48"][0]
    built: list = []
    assemble = solve_job.assemble
    monkeypatch.setattr(solve_job, "assemble", lambda m, law: built.append(law.name)
                        or assemble(m, law))
    first = run_job(job)
    again = run_job(pickle.loads(pickle.dumps(job)))
    assert built == ["eq48"]
    other = [j for j in plan(d.cases, d.control_laws) if j.cases[0].control == "eq48-half"][0]
    run_job(other)
    assert built == ["eq48", "eq48-half"]
    monkeypatch.setattr(solve_job, "_SYSTEMS", {})
    fresh = run_job(job)
    assert built == ["eq48", "eq48-half", "eq48"]
    for a, b, c in zip(first, again, fresh):
        assert a.status == b.status == c.status == "ok"
        for f in ("peak_max", "peak_min", "t_peak_max", "rms", "correlated_max"):
            x = getattr(a, f)
            if x is not None:
                np.testing.assert_array_equal(x, getattr(b, f))
                np.testing.assert_array_equal(x, getattr(c, f))
