"""Validation is what runs: a deck ``validate`` accepts never raises in ``run``.

A hypothesis property over generated decks: names with NUL characters and lone
surrogates, mass-case names, extreme speeds, densities,
gradients, amplitudes and grid sizes. Each accepted deck is run (one or two
cases of the builtin typical section) and must finish without raising: its
cases may fail, each with its reason, but the run itself may not. A refused
deck must be refused as a DeckError, never as an internal error.
"""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gustloads.deck import parse_deck
from gustloads.errors import DeckError, GustloadsError
from gustloads.runner import run_deck, validate_deck

PROPERTY_SETTINGS = settings(max_examples=30, derandomize=True, database=None, deadline=None,
                             suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                    HealthCheck.too_slow])
"""Derandomized: the same 30 decks on every run."""

NASTY_TEXT = st.sampled_from(["m", "a\x00b", "a\ud800b", "\udfff", "ok-name", "é€𝄞", " ",
                              "x" * 300, "a/b", "..", "-1"])
EXTREME = st.sampled_from([1e-300, 1e-12, 0.5, 1.0, 100.0, 1e6, 1e12, 1e154, 1e200, 1e308])


def _deck(name, model_name, speed, density, gradient, amplitude, n_psd) -> str:
    # JSON strings are valid YAML double-quoted scalars, escapes included
    q = json.dumps
    return f"""format: gustloads-deck/1
name: {q(name)}
models:
  {q(model_name)}: builtin:typical-section
model: [{q(model_name)}]
flight:
  mach: 0.0
  tas_mps: {speed!r}
  density_kgm3: {density!r}
gusts:
  - kind: discrete
    gradient_m: {gradient!r}
    amplitude_mps: {amplitude!r}
  - kind: continuous
    spectrum: dryden
    sigma_mps: {amplitude!r}
solver:
  psd_grid: {{kind: log, fmin_hz: 0.01, fmax_hz: 20.0, n: {n_psd}}}
"""


@PROPERTY_SETTINGS
@given(name=NASTY_TEXT, model_name=NASTY_TEXT, speed=EXTREME,
       density=EXTREME, gradient=EXTREME, amplitude=EXTREME,
       n_psd=st.sampled_from([2, 50, 10**9]))
def test_a_deck_validate_accepts_runs_without_raising(tmp_path_factory, name, model_name,
                                                      speed, density, gradient, amplitude,
                                                      n_psd):
    text = _deck(name, model_name, speed, density, gradient, amplitude, n_psd)
    try:
        deck = parse_deck(text, file="gen.yaml")
        validate_deck(deck)
    except DeckError:
        return  # refused cleanly, as validate would
    except GustloadsError as exc:
        pytest.fail(f"refused, but not as a deck error: {exc!r}")
    out = tmp_path_factory.mktemp("run") / "out.h5"
    run_deck(deck, out, deck_file="gen.yaml")  # may fail cases; must not raise
    assert out.exists()


BENIGN = dict(name="m", model_name="m", speed=100.0, density=1.0, gradient=100.0,
              amplitude=1.0, n_psd=50)


@pytest.mark.parametrize("change, message", [
    (dict(model_name="a\x00b"), "text with a NUL character: names and values must be "
                                "storable UTF-8"),
    (dict(name="a\ud800b"), "text with a lone surrogate (not UTF-8)"),
    (dict(speed=1e200), "dynamic pressure rho V^2/2 = inf Pa (V = 1e+200 m/s)"),
    (dict(speed=1e154), "is beyond the limit of 1e+09 Pa"),
    (dict(gradient=1e9), "gradient 1e+09 m is beyond the limit of 5000 m"),
    (dict(n_psd=10**9), "key 'solver.psd_grid.n': must be <= 200000 (the limit of gustloads), "
                        "got 1000000000"),
])
def test_what_run_cannot_take_is_refused_by_validation(change, message):
    """validate said ok, then run crashed (issue 20): each is now a deck error."""
    with pytest.raises(DeckError) as info:
        validate_deck(parse_deck(_deck(**{**BENIGN, **change}), file="gen.yaml"))
    assert message in str(info.value)


@pytest.mark.parametrize("solver", ["  time_window_s: 1.0e7\n", "  fmax_hz: 1.0e6\n",
                                    "  t_before_s: 1.0e6\n  time_window_s: 2.0e6\n"])
def test_a_time_grid_too_large_to_solve_is_refused_by_validation(tmp_path, solver):
    """A 1e7 s window passed validate, then the run hung allocating 6e8 frequencies: the
    transform size is bounded (solver.MAX_TRANSFORM_POINTS), at validation and per case."""
    from gustloads.results import read_results
    from gustloads.solver import MAX_TRANSFORM_POINTS

    deck = parse_deck(_deck(**BENIGN) + solver, file="gen.yaml")
    with pytest.raises(DeckError) as info:
        validate_deck(deck)
    msg = str(info.value)
    assert msg.startswith("gen.yaml, key 'solver': case ") and "discrete-gust transform" in msg
    assert f"more than {MAX_TRANSFORM_POINTS}" in msg
    s = run_deck(deck, tmp_path / "out.h5", deck_file="gen.yaml")  # the case fails, at once
    r = read_results(tmp_path / "out.h5")
    status = dict(zip(r.cases["gust_kind"].astype(str), r.cases["status"].astype(str)))
    assert s.n_failed == 1 and status == {"discrete": "failed", "continuous": "ok"}


def test_the_benign_deck_is_accepted_and_runs(tmp_path):
    deck = parse_deck(_deck(**BENIGN), file="gen.yaml")
    validate_deck(deck)
    s = run_deck(deck, tmp_path / "out.h5", deck_file="gen.yaml")
    assert s.n_run == 2 and s.n_failed == 0
