"""build-fe on a synthetic beam wing (tests/fe_wing.py): every card path and the mirror.

Constrained modes against beam theory, SPLINE1/SPLINE5 cards against the YAML spline
spec, AEFACT divisions, AESURF control shapes, and a mirrored half model against the
full-span model it is half of.
"""

import numpy as np
import pytest
from fe_wing import CHORD, EI_Z, LSPAN, M_BEAM, M_LE, M_TE, N_EL, SPAN, X_HINGE, write_wing

from gustloads.fe.bdf import read_bdf
from gustloads.fe.modes import compute_modes
from gustloads.fe.structure import (
    coords_from_bulk,
    dof_sets,
    grids_from_bulk,
    read_matrices,
    reduce_structure,
)

BEAM_FREQ_RTOL = 0.01
"""Lumped masses on 16 elements against the continuous cantilever's first bending
frequency 1.8751^2/(2 pi) sqrt(EI/(mu L^4)) (the edge masses also couple a little
torsion in)."""
SAME_TOL = 1e-9
"""Quantities that two routes must give equal up to round-off, relative."""


def _structure(spec):
    folder = spec.parent
    b = read_bdf(folder / "struct.bdf")
    g = grids_from_bulk(b, coords_from_bulk(b))
    m = read_matrices(folder / "wing.op4", ["KGG", "MGG", "GM"])
    return reduce_structure(g, dof_sets(b, g), m["KGG"], m["MGG"], m["GM"])


def test_cantilever_modes_against_beam_theory_and_cutoff(tmp_path):
    st = _structure(write_wing(tmp_path, half=True, spc="123456"))
    md = compute_modes(st, fmax_hz=8.0, rigid=(), free_free=False)
    mu = (M_BEAM + M_LE + M_TE) / (SPAN / N_EL)
    f1 = 1.87510407**2 / (2 * np.pi) * np.sqrt(EI_Z / (mu * SPAN**4))
    assert abs(md.freq_hz[0] / f1 - 1) < BEAM_FREQ_RTOL, (md.freq_hz[0], f1)
    assert np.all(md.freq_hz <= 8.0) and md.all_elastic_hz[md.freq_hz.size] > 8.0
    with pytest.raises(Exception, match="constrained structure has no rigid modes"):
        compute_modes(st, n_elastic=2, rigid=("heave",), free_free=False)


def test_free_free_modes_need_the_rigid_roots(tmp_path):
    st = _structure(write_wing(tmp_path, half=True, spc="123456"))
    with pytest.raises(Exception, match=r"rigid mode\(s\) \['heave'\] are not free in this "
                                        r"structure \(free: none\)"):
        compute_modes(st, n_elastic=2, rigid=("heave",), free_free=True)


@pytest.fixture(scope="module")
def builds(tmp_path_factory):
    pytest.importorskip("panelaero")
    from gustloads.fe.build import build_fe

    out = {}
    for key, half, spline in (("ips", False, "yaml-ips"), ("card", False, "card-ips"),
                              ("beam", False, "card-beam"), ("half", True, "yaml-ips")):
        spec = write_wing(tmp_path_factory.mktemp(key), half=half, spline=spline)
        out[key] = build_fe(spec)[0]
    return out


def test_spline1_cards_equal_the_yaml_spline_spec(builds):
    from dataclasses import replace

    from gustloads.model.hdf5 import model_fingerprint

    # the description names the spec file (another folder); everything else is equal
    a, b = (replace(builds[k], description="") for k in ("card", "ips"))
    assert model_fingerprint(a) == model_fingerprint(b)


def test_beam_spline_gives_the_same_rigid_aerodynamics(builds):
    a, b = builds["ips"].aero[0], builds["beam"].aero[0]
    rig = np.s_[:, :2, :2]
    assert np.abs(a.Q_hh[rig] - b.Q_hh[rig]).max() < SAME_TOL * np.abs(a.Q_hh[rig]).max()
    # the elastic modes move the boxes differently (so this comparison can fail)
    assert np.abs(a.Q_hh[:, 2, 2] - b.Q_hh[:, 2, 2]).max() > 1e-3 * np.abs(a.Q_hh[:, 2, 2]).max()


def test_mirrored_half_model_equals_the_full_span_model(builds):
    full, half = builds["ips"], builds["half"]
    fs = full.structure.K_hh.diagonal()
    # the half model's modes are the symmetric modes of the full one (rigid first)
    w_half = np.sqrt(half.structure.K_hh.diagonal() / half.structure.M_hh.diagonal())
    w_full = np.sqrt(fs)
    for w in w_half[2:4]:
        assert np.min(np.abs(w_full / w - 1)) < SAME_TOL
    # the half model's rigid modes are normalised on half the mass (amplitudes sqrt 2
    # larger) and its generalized matrices doubled: Q_half = 2 (sqrt 2)^2 Q_full / 2
    Qf, Qh = full.aero[0].Q_hh[:, :2, :2], half.aero[0].Q_hh[:, :2, :2]
    assert np.abs(Qh - 2 * Qf).max() < 1e-9 * np.abs(Qf).max()
    # root loads (one wing, not doubled) per physical heave acceleration
    # (mass-normalised heave: 1 m/s^2 is sqrt(mass) of modal acceleration)
    i = list(full.outputs.names).index("ROOT_Fz")
    assert full.outputs.D2[i, 0] * np.sqrt(1088.0) == pytest.approx(
        half.outputs.D2[i, 0] * np.sqrt(544.0), rel=SAME_TOL)
    assert full.outputs.D2[i, 0] * np.sqrt(1088.0) == pytest.approx(-527.0, rel=SAME_TOL)


def test_aefact_divisions_and_aesurf_control_shape(tmp_path):
    from gustloads.fe.bdf import read_bdfs
    from gustloads.fe.build import _controls
    from gustloads.fe.lattice import boxes_from_bulk
    from gustloads.fe.spec import Spec

    spec = write_wing(tmp_path, half=False)
    b = read_bdfs([tmp_path / "aero.bdf"])
    co = coords_from_bulk(b)
    boxes = boxes_from_bulk(b, co)
    right = boxes.caero == 10001
    edges = np.unique(np.round(boxes.corners[right][:, :, 1], 9))
    assert np.allclose(edges, np.array(LSPAN) * SPAN)
    names, zf, zj, sl = _controls(Spec({}, {}, str(spec), tmp_path), b, co, boxes)
    assert names == ("ailr",)
    ail = np.flatnonzero(zf[:, 0])
    assert ail.size == 2 and np.all(boxes.offset_l[ail, 0] > X_HINGE)
    # unit rotation about the hinge (y axis of CORD2R 31 at x = 1.5), trailing edge down
    assert np.allclose(zf[ail, 0], -(boxes.offset_l[ail, 0] - X_HINGE))
    assert np.allclose(zj[ail, 0], -(boxes.offset_j[ail, 0] - X_HINGE))
    assert np.allclose(sl[ail, 0], -1.0)
    assert boxes.offset_l[ail, 0] == pytest.approx(CHORD * (0.75 + 0.25 / 4))


def test_several_mach_numbers_give_one_aero_set_each(tmp_path):
    pytest.importorskip("panelaero")
    from gustloads.fe.build import build_fe

    spec = write_wing(tmp_path, half=False, k=(0.0, 0.3))
    model, _ = build_fe(spec, overrides={"aero.mach": [0.0, 0.5]})
    assert [a.label for a in model.aero] == ["M0.00", "M0.50"]
    lift = [-a.Q_hh[0, 0, 1].real for a in model.aero]  # heave force per pitch, k = 0
    # compressibility raises the lift slope: Prandtl-Glauert 1/sqrt(1 - M^2) = 1.155 in 2-D,
    # less on a finite wing (aspect ratio 8 here)
    assert 1.05 < lift[1] / lift[0] < 1.155
