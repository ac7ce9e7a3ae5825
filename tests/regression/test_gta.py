"""Regression tests of the built-in GTA-like model (gustloads/builtin/data/gta.h5).

Fast tests read the committed file only. Tests marked ``slow`` run the
generator or panelaero's DLM and are skipped when panelaero is missing.
Hand values are those of docs/gta.md.
"""

from __future__ import annotations

import importlib.util
from importlib.metadata import version
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.special import hankel2

import gustloads.builtin
from gustloads.aero import gust_phase, interpolate_aero, interpolation_weights
from gustloads.model.hdf5 import read_model

GTA_FILE = Path(next(iter(gustloads.builtin.__path__))) / "data" / "gta.h5"
HAS_PANELAERO = importlib.util.find_spec("panelaero") is not None
needs_panelaero = pytest.mark.skipif(
    not HAS_PANELAERO, reason="panelaero is not installed (make test-slow installs .[build])")

SEMISPAN, CHORD, X_EA = 9.5, 2.3, 6.9 + 0.4 * 2.3
HEAVE, PITCH, WING_BENDING_1 = 0, 1, 2
N_SYM = 9
"""The symmetric modes come first (then the nine antisymmetric ones, test_gta_lateral.py)."""


@pytest.fixture(scope="module")
def gta():
    return read_model(GTA_FILE)


@pytest.fixture(scope="module")
def rows(gta):
    return {name: i for i, name in enumerate(gta.outputs.names)}


def _freq_hz(model) -> np.ndarray:
    """Natural frequencies of the symmetric modes, Hz."""
    st = model.structure
    S = slice(0, N_SYM)
    return np.sqrt(np.diag(st.K_hh)[S] / np.diag(st.M_hh)[S]) / (2 * np.pi)


# --------------------------------------------------------------------------- file

def test_attributes(gta):
    assert gta.name == "gta"
    assert gta.reference_length == pytest.approx(1.15)  # half the chord
    assert gta.gust_reference_x == pytest.approx(6.9)  # wing leading edge
    assert gta.controls.names == ("aileron", "roll_aileron", "rudder")
    assert gta.n_modes == 18
    aero, anti = gta.aero
    assert aero.label == "M0.30" and aero.mach == pytest.approx(0.3)
    assert aero.symmetry == "symmetric" and anti.symmetry == "antisymmetric"
    assert aero.k.size == 17 and aero.k[0] == 0.0 and aero.k[-1] == pytest.approx(3.0)
    assert aero.has_boxes
    assert set(np.unique(aero.zone)) == {0, 1, 2}
    # horizontal surfaces face the gust, the fin does not
    assert np.all(aero.n_z[aero.zone < 2] == 1.0) and np.all(aero.n_z[aero.zone == 2] == 0.0)
    assert np.all(aero.Q_hj[:, :, aero.zone == 2] == 0)
    assert aero.x_j.min() > 6.9 and aero.x_j.max() < 22.0
    assert gta.outputs.names[:2] == ("wingtip_acc", "root_shear")
    assert {"root_bending", "root_torsion", "shear_40", "bending_70"} <= set(gta.outputs.names)
    assert GTA_FILE.stat().st_size < 5e6
    with h5py.File(GTA_FILE, "r") as f:
        assert f.attrs["format_version"] == 1 and f.attrs["format_minor_version"] == 1


def test_structure_modes(gta):
    st = gta.structure
    f = _freq_hz(gta)
    names = st.mode_names[:N_SYM]
    assert names[:2] == ("heave", "pitch")
    # exact rigid-body modes: zero stiffness rows and no damping
    assert np.all(st.K_hh[:2] == 0) and np.all(st.K_hh[:, :2] == 0)
    assert np.all(st.B_hh[:2] == 0)
    assert np.all(np.diff(f[2:]) > 0)
    assert names[WING_BENDING_1] == "wing bending 1"
    assert 2.0 < f[WING_BENDING_1] < 6.0
    fus = [fi for fi, n in zip(f, names) if n.startswith("fuselage bending")]
    assert any(28.0 <= fi <= 36.0 for fi in fus), (names, f)  # the seed's notch target
    # 2 zeta omega m on the elastic modes
    m = np.diag(st.M_hh)[:N_SYM]
    np.testing.assert_allclose(np.diag(st.B_hh)[2:N_SYM], 2 * 0.02 * 2 * np.pi * f[2:] * m[2:])


def test_mass_and_cg(gta, rows):
    st = gta.structure
    # heave is a unit translation: its generalized mass is the aircraft mass
    assert st.M_hh[HEAVE, HEAVE] == pytest.approx(7203.7, rel=1e-3)
    # pitch is a unit rotation about the CG: the tip accelerometer (on the
    # elastic axis) moves by -(x_ea - x_cg) per rad
    x_cg = X_EA + gta.outputs.D2[rows["wingtip_acc"], PITCH]
    assert x_cg == pytest.approx(7.70, abs=1e-3)  # design CG, 34.8 % chord
    assert 1.0e5 < st.M_hh[PITCH, PITCH] < 2.0e5  # I_yy, kg m^2 (k_y = 4.3 m)


def test_steady_lift_slope(gta):
    """Steady lift of the aircraft per unit angle of attack vs a hand value.

    Hand value: Helmbold (Prandtl-Glauert) for the wing, AR = 8.26, plus the
    horizontal tail (AR = 4.125, S_ht/S = 0.2416) in a downwash
    d eps/d alpha = 0.35: 5.124 + 0.2416 * 4.04 * 0.65 = 5.76 per rad (S = 43.7 m^2).
    The lattice gives 5.61 (the rectangular wing alone 4.83, 5.6 % below
    Helmbold's elliptic-loading value; see test_wing_lift_slope_dlm).
    """
    aero = gta.aero[0]
    # rigid pitch at k = 0 is a uniform unit angle of attack; -q Q_hh is the force
    cla = -aero.Q_hh[0, HEAVE, PITCH].real / 43.7
    a_w, a_h = 19.0**2 / 43.7, 6.6**2 / (6.6 * 1.6)
    beta = np.sqrt(1 - 0.3**2)
    helmbold = lambda a: 2 * np.pi * a / (2 + np.sqrt(a**2 * beta**2 + 4))  # noqa: E731
    hand = helmbold(a_w) + (6.6 * 1.6 / 43.7) * helmbold(a_h) * (1 - 0.35)
    assert cla == pytest.approx(hand, rel=0.08)
    assert aero.Q_hh[0, PITCH, PITCH].real > 0  # statically stable in pitch


def test_force_summation_aero(gta, rows):
    """At k = 0, a unit pitch (uniform angle of attack) gives the outboard box lift."""
    aero = gta.aero[0]
    horizontal = aero.n_z == 1
    for name in ("root_shear", "shear_40", "shear_70", "root_bending", "root_torsion"):
        y = rows[name]
        # y = q Q_yh xi with xi_pitch = 1; the box forces per unit angle are -Q_yj
        lift = -aero.Q_yj[0, y, horizontal].sum()
        assert aero.Q_yh[0, y, PITCH] == pytest.approx(lift, rel=1e-10)
    s = [aero.Q_yh[0, rows[n], PITCH].real for n in ("root_shear", "shear_40", "shear_70")]
    assert s[0] > s[1] > s[2] > 0
    # the outboard wing carries most of the half aircraft's lift
    half_total = -0.5 * aero.Q_hh[0, HEAVE, PITCH].real
    assert 0.65 < s[0] / half_total < 0.9
    # centre of pressure of the outboard lift: ~45 % of the way to the tip ...
    arm = aero.Q_yh[0, rows["root_bending"], PITCH].real / s[0]
    assert 0.40 < arm / (SEMISPAN - 0.95) < 0.50
    # ... and near the quarter chord, ahead of the elastic axis (40 % chord)
    x_cp = X_EA - aero.Q_yh[0, rows["root_torsion"], PITCH].real / s[0]
    assert x_cp == pytest.approx(6.9 + 0.25 * CHORD, abs=0.05 * CHORD)
    # the accelerometer has no aerodynamic part
    assert np.all(aero.Q_yj[:, rows["wingtip_acc"]] == 0)


def test_force_summation_inertia(gta, rows):
    """A rigid heave acceleration a gives a root shear -m_outboard a."""
    D2 = gta.outputs.D2
    # hand masses outboard of y = 0.95 m (docs/gta.md): wing structure
    # 580 * 0.864, fuel 450, engine 430, aileron 14
    m_root = 580 * (1.4 * 8.55 - 0.4 * (9.5**2 - 0.95**2) / 9.5) / 9.5 + 450 + 430 + 14
    assert -D2[rows["root_shear"], HEAVE] == pytest.approx(m_root, rel=1e-9)
    # outboard of 40 % (3.8 m): structure 580 * 0.504, 5 of the 11 fuel elements, aileron
    m_40 = 580 * (1.4 * 5.7 - 0.4 * (9.5**2 - 3.8**2) / 9.5) / 9.5 + 450 * 5 / 11 + 14
    assert -D2[rows["shear_40"], HEAVE] == pytest.approx(m_40, rel=1e-9)
    assert D2[rows["wingtip_acc"], HEAVE] == pytest.approx(1.0)
    # a TE-down aileron acceleration throws the aileron CG (0.1725 m aft of the
    # hinge) down: inertia force up on the wing
    assert gta.outputs.D2c[rows["root_shear"], 0] == pytest.approx(14 * 0.1725)


def test_aileron_and_gust_signs(gta):
    aero = gta.aero[0]
    # TE-down aileron lifts: generalized force on heave -q Q_hc > 0
    assert aero.Q_hc[0, HEAVE, 0].real < 0
    # an upward gust lifts: -(q/V) Q_hG > 0 on heave at low k
    w = interpolation_weights(aero.k, np.array([0.0]))
    from gustloads.aero import box_gust_column

    q_hg = box_gust_column(w, aero.Q_hj, aero.x_j, aero.n_z, 6.9, gta.reference_length)
    assert q_hg[0, HEAVE].real < 0


# --------------------------------------------------------------------------- panelaero

def _theodorsen_uniform(k: float) -> complex:
    """2-D lift slope 2 pi C(k) + i pi k of a uniform oscillating upwash (k on half chord)."""
    c = hankel2(1, k) / (hankel2(1, k) + 1j * hankel2(0, k))
    return 2 * np.pi * c + 1j * np.pi * k


@pytest.mark.slow
@needs_panelaero
def test_panelaero_symmetry_finding():
    """Explicit mirror vs panelaero's xz_symmetry=True on a rectangular wing.

    AR = 20 (chord 1 m, 4 x 40 boxes per side), Mach 0, uniform oscillating
    upwash at k = 0.1 (half chord). The centre strip of the explicitly mirrored
    lattice matches strip-theory Theodorsen within 3 % (measured 2.3 %); panelaero
    2025.8's xz_symmetry=True is off by 40 % there and 8 % in total lift
    (docs/gta.md: the DLM kernel loses the 180 deg dihedral of mirrored boxes).
    """
    from panelaero import DLM

    from gustloads.builtin import gta as g

    right = g._surface((0.0, 0.0, 0.0), (0.0, 10.0, 0.0), 1.0, 4, 40)
    n = right["n"]
    full = g._join(right, g._mirror(right))
    kb = 0.1
    Q = DLM.calc_Qjjs(full, [0.0], [kb / 0.5])[0, 0]  # panelaero's k is omega / V
    mirror = (Q[:n, :n] + Q[:n, n:]) @ np.ones(n)
    xz = DLM.calc_Qjjs(right, [0.0], [kb / 0.5], xz_symmetry=True)[0, 0] @ np.ones(n)
    a = right["A"]
    centre = slice(0, 4)  # the strip at the plane of symmetry
    cl = lambda cp, s=slice(None): a[s] @ cp[s] / a[s].sum()  # noqa: E731
    theo = _theodorsen_uniform(kb)
    assert abs(cl(mirror, centre) - theo) / abs(theo) < 0.03
    if version("panelaero") == "2025.8":
        assert abs(cl(xz, centre) - theo) / abs(theo) > 0.2
        assert abs(cl(xz) - cl(mirror)) / abs(cl(mirror)) > 0.05
        # the steady part is right
        q0 = DLM.calc_Qjjs(full, [0.0], [0.0])[0, 0]
        x0 = DLM.calc_Qjjs(right, [0.0], [0.0], xz_symmetry=True)[0, 0]
        np.testing.assert_allclose(x0, q0[:n, :n] + q0[:n, n:], rtol=1e-9, atol=1e-12)


@pytest.mark.slow
@needs_panelaero
def test_wing_lift_slope_dlm():
    """The GTA wing lattice alone (8 x 30 boxes per side) at Mach 0.3, k = 0.

    Hand values: Helmbold 5.124 per rad, rectangular lifting line 5.056; the
    lattice gives 4.83 (a lifting surface lies a few % below lifting line at
    AR = 8.3; refining to 16 x 60 boxes changes it by 0.5 %).
    """
    from panelaero import DLM

    from gustloads.builtin import gta as g

    wing = g._surface((6.9, 0.0, 0.0), (6.9, 9.5, 0.0), 2.3, 8, 30)
    n = wing["n"]
    Q = DLM.calc_Qjjs(g._join(wing, g._mirror(wing)), [0.3], [0.0])[0, 0]
    cla = wing["A"] @ ((Q[:n, :n] + Q[:n, n:]) @ np.ones(n)) / wing["A"].sum()
    a, beta = 19.0**2 / 43.7, np.sqrt(1 - 0.3**2)
    helmbold = 2 * np.pi * a / (2 + np.sqrt(a**2 * beta**2 + 4))
    assert cla.real == pytest.approx(helmbold, rel=0.07)
    assert cla.real == pytest.approx(5.056, rel=0.05)


@pytest.mark.slow
@needs_panelaero
def test_spiral_interpolation_vs_direct_dlm(gta):
    """Off-table k: per-box interpolation matches a direct DLM run, naive does not.

    Seed Fig. 2: with x0 = -51.4 m the gust column spirals in k; interpolating
    the smooth Q_hj and applying the exact phase (gustloads.aero) is accurate
    for any x0, interpolating a ready Q_hG referenced to x0 = -51.4 m is not.
    """
    from gustloads.builtin.gta import build_gta

    aero, L = gta.aero[0], gta.reference_length
    k_off = np.array([0.25, 1.35])  # between table points 0.2/0.3 and 1.2/1.5
    direct = build_gta(k=tuple(k_off)).aero[0]
    np.testing.assert_allclose(direct.x_j, aero.x_j)
    w = interpolation_weights(aero.k, k_off)
    for x0 in (-51.4, 6.9):
        ia = interpolate_aero(aero, k_off, L=L, x0=x0)
        ref = np.einsum("khj,kj->kh", direct.Q_hj,
                        -direct.n_z * gust_phase(k_off, direct.x_j, x0, L))
        # the antisymmetric modes take no vertical gust force: compared absolutely there
        live = np.abs(ref) > 1e-12 * np.abs(ref).max()
        assert np.all(np.abs(ia.Q_hG[~live]) <= 1e-10 * np.abs(ref).max()), x0
        err = np.abs(ia.Q_hG[live] - ref[live]) / np.abs(ref[live])
        assert err.max() < 0.005, (x0, err)
        if x0 < 0:
            ready = np.einsum("khj,kj->kh", aero.Q_hj,
                              -aero.n_z * gust_phase(aero.k, aero.x_j, x0, L))
            naive = w.apply(ready)
            miss = np.abs(naive[:, WING_BENDING_1] - ref[:, WING_BENDING_1])
            assert np.all(miss / np.abs(ref[:, WING_BENDING_1]) > 0.3)


@pytest.mark.slow
@needs_panelaero
def test_regenerate_matches_committed_file(gta):
    from gustloads.builtin.gta import build_gta

    new = build_gta()
    assert new.structure.mode_names == gta.structure.mode_names
    assert new.outputs.names == gta.outputs.names
    assert new.controls.names == gta.controls.names

    def same(a, b, name):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape, name
        scale = max(float(np.max(np.abs(b))), 1e-300)
        assert np.max(np.abs(a - b)) <= 1e-7 * scale, name

    for name in ("M_hh", "B_hh", "K_hh"):
        same(getattr(new.structure, name), getattr(gta.structure, name), name)
    same(new.controls.M_hc, gta.controls.M_hc, "M_hc")
    for name in ("D0", "D1", "D2", "D2c"):
        same(getattr(new.outputs, name), getattr(gta.outputs, name), name)
    assert [a.label for a in new.aero] == [b.label for b in gta.aero]
    for a, b in zip(new.aero, gta.aero):
        assert a.symmetry == b.symmetry
        for name in ("k", "Q_hh", "Q_hc", "Q_hj", "x_j", "n_z", "n_y", "zone", "Q_yh", "Q_yc",
                     "Q_yj"):
            if getattr(b, name) is None:
                assert getattr(a, name) is None, name
            else:
                same(getattr(a, name), getattr(b, name), name)
