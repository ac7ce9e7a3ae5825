"""gustloads model export-ss: a deck case's state-space model for control design."""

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


# The GTA is left out since it gained antisymmetric modes: the state-space method solves a
# vertical gust on the symmetric family alone (runner.methods.solved_model), export-ss
# writes the whole model.
@pytest.mark.parametrize("deck, pattern", [("typical_section.yaml", None)])
def test_export_ss_is_the_system_the_state_space_method_solves(tmp_path, deck, pattern):
    """export-ss --zone-inputs writes exactly the system the runner's state-space method uses."""
    from dataclasses import replace

    from gustloads.deck import load_deck
    from gustloads.jobs import OPEN_LOOP
    from gustloads.runner import load_model
    from gustloads.runner.methods import state_space_discrete

    out = tmp_path / "ss.npz"
    args = ["model", "export-ss", str(DECKS / deck), "-o", str(out), "--zone-inputs"]
    assert _code(args + (["--case", pattern] if pattern else [])) == 0
    d = load_deck(DECKS / deck)
    case = next(c for c in d.cases if pattern is None or c.id.endswith(pattern[1:]))
    case = replace(case, solver=replace(case.solver, method="state-space"))
    law = None if case.control == OPEN_LOOP else d.control_laws[case.control]
    gust = next(c.gust for c in d.cases if c.gust.kind == "discrete")
    run, _ = state_space_discrete(load_model(case.model), case, [gust], law, False)
    z = np.load(out, allow_pickle=False)
    for k in "ABCD":
        assert np.array_equal(z[k], getattr(run.system, k)), k
