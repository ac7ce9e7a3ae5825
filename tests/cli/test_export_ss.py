"""gustloads model export-ss: a deck case's state-space model for control design."""

import fnmatch
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from gustloads.builtin import load_builtin
from gustloads.cli import main
from gustloads.control import transfer_matrix
from gustloads.jobs import FlightCondition
from gustloads.solver import frequency_response

DECKS = Path(__file__).resolve().parents[2] / "decks"
SS_FRF_TOL = 1e-2
"""Exported model's gust-to-lift response vs the frequency-domain solver (rational fit)."""
SS_GTA_FRF_TOL = 2.5e-2
"""The same on the GTA, relative to each output's largest |H| below the table's top: the
runner's rational fit there has an error of 1.8e-2 (export-ss prints it); 1.4e-2 seen."""
SS_PADE_FRF_TOL = 2e-3
"""Default export (Pade delays between zones) vs exact zone delays, relative to each
output's largest |H|: each of the GTA's two delayed zones is within 1e-3 of its delay
(``statespace.PADE_DELAY_TOL``) up to the table's top; 3e-6 seen."""


def _code(args) -> int:
    try:
        main(args)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def test_export_ss_mat_matches_the_frequency_domain(tmp_path, capsys):
    out = tmp_path / "ts.mat"
    assert _code(["model", "export-ss", str(DECKS / "typical_section.yaml"), "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    m = scipy.io.loadmat(out)
    A, B, C, D = (m[k] for k in "ABCD")
    names = [str(np.ravel(x)[0]) for x in np.ravel(m["output_names"])]
    inputs = [str(np.ravel(x)[0]) for x in np.ravel(m["input_names"])]
    assert inputs == ["w_G", "dw_G/dt"] and A.shape[0] == B.shape[0] == C.shape[1]
    model = load_builtin("typical-section")
    V = float(m["V"].ravel()[0])
    fl = FlightCondition(mach=0.0, tas_mps=V, density_kgm3=1.225)
    om = np.array([2.0, 10.0, 40.0, 120.0])
    x0 = float(np.ravel(m["gust_x0"])[0])
    fd = frequency_response(model, fl, om, x0=x0, extrapolation="hold")
    H = transfer_matrix(A, B, C, D, 1j * om)
    i = names.index("lift")
    hw = H[:, i, 0] + 1j * om * H[:, i, 1]  # {w, w'} = {1, i omega} w
    np.testing.assert_allclose(hw, fd.H[:, i], rtol=SS_FRF_TOL)


def test_export_ss_refuses_to_overwrite_and_bad_names(tmp_path, capsys):
    out = tmp_path / "ts.npz"
    out.write_bytes(b"precious")
    assert _code(["model", "export-ss", str(DECKS / "typical_section.yaml"), "-o", str(out)]) == 2
    assert out.read_bytes() == b"precious"
    assert "exists; pass --overwrite" in capsys.readouterr().err
    assert _code(["model", "export-ss", str(DECKS / "typical_section.yaml"), "-o",
                  str(tmp_path / "x.txt")]) == 2
    assert _code(["model", "export-ss", str(DECKS / "typical_section.yaml"), "-o",
                  str(tmp_path / "y.npz"), "--case", "nomatch*"]) == 2
    err = capsys.readouterr().err
    assert "expected a .mat or .npz" in err and "no case id matches 'nomatch*'" in err
    assert not (tmp_path / "y.npz").exists() and not list(tmp_path.glob(".*"))


@pytest.mark.parametrize("zones", [False, True])
def test_export_ss_gta_closed_loop_zones(tmp_path, zones):
    out = tmp_path / "gta.npz"
    args = ["model", "export-ss", str(DECKS / "gta_discrete.yaml"), "-o", str(out),
            "--case", "*eq48"]
    assert _code(args + (["--zone-inputs"] if zones else [])) == 0
    z = np.load(out, allow_pickle=False)
    nin = z["B"].shape[1]
    assert nin == (6 if zones else 2)  # wing, tail, fin zones; or one pair through Pade
    assert any(s.startswith("aileron_actuator") or "act" in s for s in z["state_names"])
    assert np.max(np.linalg.eigvals(z["A"]).real) < 1e-6  # the closed loop is stable


def _runner_state_space(deck, pattern):
    """The case, its law and the system the runner's state-space method solves it with.

    The mode family is chosen here independently of the runner: a vertical gust on the
    two-halves GTA excites the symmetric modes alone (``directions.family_model``).
    """
    from dataclasses import replace

    from gustloads.deck import load_deck
    from gustloads.directions import family_model
    from gustloads.jobs import OPEN_LOOP
    from gustloads.runner import load_model
    from gustloads.runner.methods import state_space_discrete

    d = load_deck(DECKS / deck)
    case = next(c for c in d.cases if pattern is None or fnmatch.fnmatchcase(c.id, pattern))
    case = replace(case, solver=replace(case.solver, method="state-space"))
    law = None if case.control == OPEN_LOOP else d.control_laws[case.control]
    model = family_model(load_model(case.model), ["vertical"])  # unchanged: one family
    gust = next(c.gust for c in d.cases if c.gust.kind == "discrete")
    run, _ = state_space_discrete(model, case, [gust], law, False)
    return case, law, model, run.system


def _gust_frf(z, omega):
    """The exported system's response to a unit gust at its first zone's x0, (nf, ny)."""
    H = transfer_matrix(z["A"], z["B"], z["C"], z["D"], 1j * omega)
    x0, V = np.ravel(z["gust_x0"]), float(z["V"])
    w = 1j * omega[:, None]
    # input pair {w_G, dw_G/dt} of zone i: the gust reaches it (x0_i - x0_0)/V later
    return sum((H[:, :, 2 * i] + w * H[:, :, 2 * i + 1])
               * np.exp(-1j * omega * (x0[i] - x0[0]) / V)[:, None] for i in range(x0.size))


@pytest.mark.parametrize("deck, pattern", [
    ("typical_section.yaml", None),
    pytest.param("gta_discrete.yaml", "*/open-loop", marks=pytest.mark.slow),
    pytest.param("gta_discrete.yaml", "*/eq48", marks=pytest.mark.slow),
])
def test_export_ss_is_the_system_the_state_space_method_solves(tmp_path, deck, pattern):
    """export-ss --zone-inputs writes exactly the system the runner's state-space method uses."""
    out = tmp_path / "ss.npz"
    args = ["model", "export-ss", str(DECKS / deck), "-o", str(out), "--zone-inputs"]
    assert _code(args + (["--case", pattern] if pattern else [])) == 0
    _, _, model, system = _runner_state_space(deck, pattern)
    z = np.load(out, allow_pickle=False)
    assert int(z["n_modes"]) == model.n_modes
    for k in "ABCD":
        assert np.array_equal(z[k], getattr(system, k)), k


def test_export_ss_frequency_response_is_the_runners(tmp_path):
    """The default export (zones joined by Pade delays) responds as the runner's systems do.

    A vertical-gust case of the two-halves GTA: the exported state space is that of the
    symmetric family (9 of the 18 modes), its gust frequency response equals the one of
    the state-space method's system (exact zone delays) to the Pade tolerance and the
    frequency-domain solver's (tabulated aerodynamics) to the rational fit's, up to the
    top of the aero table; the antisymmetric outputs are exactly zero in all three.
    """
    from gustloads.runner import load_model

    out = tmp_path / "gta.npz"
    pattern = "*/open-loop"
    assert _code(["model", "export-ss", str(DECKS / "gta_discrete.yaml"), "-o", str(out),
                  "--case", pattern]) == 0
    case, _, model, system = _runner_state_space("gta_discrete.yaml", pattern)
    z = np.load(out, allow_pickle=False)
    assert load_model(case.model).n_modes == 2 * model.n_modes == 2 * int(z["n_modes"])
    assert list(z["output_names"]) == list(system.output_names)
    aero = model.aero_for_mach(case.flight.aero_set_mach, case.solver.mach_tolerance)
    omega = np.linspace(0.5, aero.k[-1] * case.flight.tas_mps / model.reference_length, 80)
    exported = _gust_frf(z, omega)
    runner_ss = _gust_frf({"A": system.A, "B": system.B, "C": system.C, "D": system.D,
                           "gust_x0": system.gust_x0, "V": case.flight.tas_mps}, omega)
    fd = frequency_response(model, case.flight, omega, x0=float(np.ravel(z["gust_x0"])[0]),
                            interpolation=case.solver.interpolation, extrapolation="hold",
                            mach_tolerance=case.solver.mach_tolerance).H
    scale = np.abs(fd).max(axis=0)
    excited = scale > 0
    assert excited.sum() >= 10 and not excited.all()  # wing loads; the fin's are at rest
    for name, ref, tol in (("state-space method", runner_ss, SS_PADE_FRF_TOL),
                           ("frequency domain", fd, SS_GTA_FRF_TOL)):
        err = np.abs(exported - ref)[:, excited].max(axis=0) / scale[excited]
        assert err.max() < tol, (name, err.max())
        assert np.all(exported[:, ~excited] == 0) and np.all(ref[:, ~excited] == 0), name
