"""Gust axes (issue 15): model format 1.1, per-axis FRFs, angle combination, lateral spectra."""

from __future__ import annotations

from dataclasses import replace

import h5py
import numpy as np
import pytest
from scipy import integrate

from gustloads.directions import along, axes_needed, axis_weights, family_model, mode_families
from gustloads.errors import ModelError
from gustloads.gusts import (
    dryden_lateral_psd,
    dryden_psd,
    gust_psd,
    von_karman_lateral_psd,
    von_karman_psd,
)
from gustloads.jobs import ContinuousGust, DiscreteGust, FlightCondition, SolverSettings
from gustloads.model import AeroSet, Controls, Model, Outputs, Structure
from gustloads.model.hdf5 import model_fingerprint, read_model, write_model
from gustloads.solver import continuous_responses, discrete_responses, frequency_response

ANGLE_TOL = 1e-12
"""A gust at angle theta vs cos theta vertical + sin theta lateral (relative to the peak)."""
PSD_TOL = 1e-6
"""Integral of a lateral spectrum vs sigma^2 (relative)."""

NK, NJ = 6, 7
FLIGHT = FlightCondition(mach=0.5, tas_mps=150.0, density_kgm3=0.9)


def _structure(n):
    rng = np.random.default_rng(3)
    f = np.linspace(2.0, 9.0, n)
    m = 1.0 + rng.random(n)
    return Structure(M_hh=np.diag(m), B_hh=np.diag(0.04 * 2 * np.pi * f * m),
                     K_hh=np.diag(m * (2 * np.pi * f) ** 2))


def _tables(rng, n, ny, nj, nc=1, rows=None):
    """Smooth random tables (nk, ., .); ``rows`` restricts the active modes."""
    k = np.linspace(0.0, 1.5, NK)

    def smooth(*shape):
        a = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
        b = rng.standard_normal(shape)
        return a[None] * (0.2 + k[:, None, None]) + b[None]

    act = np.zeros(n, bool)
    act[rows if rows is not None else slice(None)] = True
    Q_hh = smooth(n, n) * 0.05 * (act[:, None] & act[None, :])
    Q_hh[:, act, act] += 1.0  # stiffening aerodynamics on the diagonal
    return dict(k=k, Q_hh=Q_hh, Q_hj=smooth(n, nj) * act[None, :, None],
                Q_hc=smooth(n, nc) * act[None, :, None], Q_yh=smooth(ny, n) * act[None, None, :],
                Q_yc=smooth(ny, nc), Q_yj=smooth(ny, nj))


def full_model(n=4, ny=3) -> Model:
    """A full-span form-A model forced along both axes (random smooth tables)."""
    rng = np.random.default_rng(7)
    t = _tables(rng, n, ny, NJ)
    aero = AeroSet(label="M0.50", mach=0.5, symmetry="full", x_j=np.linspace(-2, 6, NJ),
                   n_z=rng.uniform(-1, 1, NJ), n_y=rng.uniform(-1, 1, NJ), **t)
    return Model(name="full", reference_length=1.0, structure=_structure(n), aero=(aero,),
                 outputs=Outputs(names=tuple(f"y{i}" for i in range(ny)), units=("N",) * ny,
                                 D0=np.zeros((ny, n)), D1=np.zeros((ny, n)),
                                 D2=rng.standard_normal((ny, n))),
                 controls=Controls(names=("c",), M_hc=np.zeros((n, 1))), gust_reference_x=0.0)


def halves_model(ny=3) -> Model:
    """Modes 0-1 symmetric, 2-3 antisymmetric: a symmetric and an antisymmetric set."""
    rng = np.random.default_rng(11)
    n = 4
    ts = _tables(rng, n, ny, NJ, rows=[0, 1])
    ta = _tables(rng, n, ny, NJ, rows=[2, 3])
    x = np.linspace(-2, 6, NJ)
    sym = AeroSet(label="M0.50", mach=0.5, x_j=x, n_z=np.ones(NJ), **ts)
    anti = AeroSet(label="M0.50-anti", mach=0.5, symmetry="antisymmetric", x_j=x,
                   n_z=np.zeros(NJ), n_y=-np.ones(NJ), **ta)
    return Model(name="halves", reference_length=1.0, structure=_structure(n),
                 aero=(anti, sym),
                 outputs=Outputs(names=tuple(f"y{i}" for i in range(ny)), units=("N",) * ny,
                                 D0=np.zeros((ny, n)), D1=np.zeros((ny, n)),
                                 D2=rng.standard_normal((ny, n))),
                 controls=Controls(names=("c",), M_hc=np.zeros((n, 1))), gust_reference_x=0.0)


def rel_diff(a, b) -> float:
    """Largest |a - b| per column over that column's peak |b| (zero columns: absolute)."""
    scale = np.abs(b).max(axis=0)
    return float(np.max(np.abs(a - b).max(axis=0) / np.where(scale > 0, scale, 1.0)))


def _form_b(model: Model, symmetry: str) -> Model:
    """The same aerodynamics with ready columns (form B) at x0 = 0."""
    from gustloads.aero import gust_phase

    a = model.aero[0]
    ph = gust_phase(a.k, a.x_j, 0.0, model.reference_length)
    col = lambda Q, nd: np.einsum("kij,kj->ki", Q, -nd * ph)  # noqa: E731
    kw = dict(label=a.label, mach=a.mach, k=a.k, Q_hh=a.Q_hh, Q_hc=a.Q_hc, Q_yh=a.Q_yh,
              Q_yc=a.Q_yc, x0_G=0.0, symmetry=symmetry)
    if a.n_y is not None:
        kw.update(Q_hG_y=col(a.Q_hj, a.n_y), Q_yG_y=col(a.Q_yj, a.n_y))
    if symmetry != "antisymmetric":
        kw.update(Q_hG=col(a.Q_hj, a.n_z), Q_yG=col(a.Q_yj, a.n_z))
    return replace(model, aero=(AeroSet(**kw),))


# --------------------------------------------------------------------------- axes


def test_axis_weights_exact_at_right_angles():
    assert axis_weights(0) == (1.0, 0.0) and axis_weights(90) == (0.0, 1.0)
    assert axis_weights(180) == (-1.0, 0.0) and axis_weights(-90) == (0.0, -1.0)
    c, s = axis_weights(30.0)
    assert c == pytest.approx(np.sqrt(3) / 2, abs=3e-16) and s == pytest.approx(0.5, abs=3e-16)
    assert axes_needed([0, 180]) == ("vertical",) and axes_needed([90]) == ("lateral",)
    assert axes_needed([0, 45]) == ("vertical", "lateral")
    with pytest.raises(ValueError):
        axis_weights(float("nan"))


@pytest.mark.parametrize("theta", [30.0, 135.0, -60.0])
@pytest.mark.parametrize("form", ["A", "B"])
def test_angle_equals_cos_vertical_plus_sin_lateral(theta, form):
    """A model whose n_z is the rotated normal, in a vertical gust, vs the combination."""
    m = full_model()
    if form == "B":
        m = _form_b(m, "full")
    omega = np.linspace(0.0, 1.5 * FLIGHT.tas_mps, 80)
    frfs = {ax: frequency_response(m, FLIGHT, omega, axis=ax) for ax in ("vertical", "lateral")}
    got = along(frfs, theta)
    c, s = axis_weights(theta)
    a = full_model().aero[0]
    rot = replace(full_model(), aero=(replace(a, n_z=c * a.n_z + s * a.n_y, n_y=None,
                                              symmetry="full"),))
    if form == "B":  # ready columns are linear in the normals too
        rot = _form_b(rot, "full")
    direct = frequency_response(rot, FLIGHT, omega)
    assert rel_diff(got.H, direct.H) < ANGLE_TOL
    np.testing.assert_allclose(got.xi, direct.xi, rtol=0, atol=ANGLE_TOL * np.abs(direct.xi).max())
    # and through the discrete path: one gust at theta, peaks of the time history
    settings = SolverSettings()
    g = DiscreteGust(gradient_m=20.0, amplitude_mps=5.0)
    r1 = discrete_responses(m, FLIGHT, [replace(g, angle_deg=theta)], settings)[0][0]
    r2 = discrete_responses(rot, FLIGHT, [g], settings)[0][0]
    top = np.abs(r2.peaks.peak_max).max()
    assert np.max(np.abs(r1.peaks.peak_max - r2.peaks.peak_max)) < 1e-10 * top


def test_directions_solved_once_per_axis():
    m = full_model()
    s = SolverSettings()
    gusts = [DiscreteGust(gradient_m=h, amplitude_mps=1.0, angle_deg=a)
             for h in (10.0, 30.0) for a in (0.0, 30.0, 90.0, 250.0)]
    *_, n_frf, _ = discrete_responses(m, FLIGHT, gusts, s)
    assert n_frf % 2 == 0 and n_frf // 2 <= 7  # two axes per window attempt, never per angle
    _, _, n, _ = continuous_responses(m, FLIGHT, [ContinuousGust(angle_deg=a)
                                                  for a in (0, 20, 90)], s)
    assert n == 2
    _, _, n, _ = continuous_responses(m, FLIGHT, [ContinuousGust()], s)
    assert n == 1


def test_vertical_path_unchanged_for_a_v1_model():
    """Angle 0 is the old vertical solve itself (same arrays, bit for bit)."""
    m = halves_model()
    sym = replace(m, aero=(m.aero[0],))  # the symmetric set alone: a format 1.0 model
    assert sym.aero[0].symmetry == "symmetric" and sym.aero[0].n_y is None
    omega = np.linspace(0, 200, 50)
    a = frequency_response(sym, FLIGHT, omega)
    b = along({"vertical": frequency_response(sym, FLIGHT, omega, axis="vertical")}, 0.0)
    np.testing.assert_array_equal(a.H, b.H)
    lat = frequency_response(sym, FLIGHT, omega, axis="lateral")
    assert np.all(lat.H[:, :-1] == 0)  # a symmetric model is not forced laterally


# --------------------------------------------------------------------------- halves


def test_halves_decouple_and_family_models():
    m = halves_model()
    s, t = mode_families(m)
    assert s.tolist() == [0, 1] and t.tolist() == [2, 3]
    omega = np.linspace(0, 200, 60)
    for axis, keep in (("vertical", s), ("lateral", t)):
        full = frequency_response(m, FLIGHT, omega, axis=axis)
        fam = family_model(m, [axis])
        assert fam.n_modes == 2 and fam.meta["family"] in ("symmetric", "antisymmetric")
        part = frequency_response(fam, FLIGHT, omega, axis=axis)
        assert rel_diff(part.H, full.H) < 1e-12
        other = np.setdiff1d(np.arange(4), keep)
        assert np.all(full.xi[:, other] == 0)  # the other family stays exactly at rest
        # and the family model is not forced along the other axis at all
        off = "lateral" if axis == "vertical" else "vertical"
        assert np.all(frequency_response(fam, FLIGHT, omega, axis=off).H[:, :-1] == 0)
    assert family_model(m, ["vertical", "lateral"]) is m
    assert family_model(full_model(), ["vertical"]).n_modes == 4  # full span: no split


def test_family_kept_whole_when_a_driven_surface_couples():
    m = halves_model()
    a = m.aero[0]
    Q_hc = np.array(a.Q_hc)
    Q_hc[:, 2:, 0] = 0.3  # control 'c' forces the antisymmetric modes too
    m2 = replace(m, aero=(replace(a, Q_hc=Q_hc), m.aero[1]))
    assert a.symmetry == "symmetric"
    assert family_model(m2, ["vertical"], drives=("c",), sensors=("y0",)) is m2
    assert family_model(m2, ["vertical"]).n_modes == 2  # nothing driven: still splits
    # a sensor blind to the symmetric modes and the vertical gust commands nothing
    o = m2.outputs
    D2 = np.array(o.D2)
    D2[2, :2] = 0.0
    sym = m2.aero[0]
    Q_yh, Q_yj = np.array(sym.Q_yh), np.array(sym.Q_yj)
    Q_yh[:, 2, :2], Q_yj[:, 2] = 0.0, 0.0
    Q_yh_a = np.array(m2.aero[1].Q_yh)
    Q_yh_a[:, 2, :2] = 0.0
    m3 = replace(m2, outputs=replace(o, D2=D2),
                 aero=(replace(sym, Q_yh=Q_yh, Q_yj=Q_yj), replace(m2.aero[1], Q_yh=Q_yh_a)))
    assert family_model(m3, ["vertical"], drives=("c",), sensors=("y2",)).n_modes == 2
    assert family_model(m3, ["vertical"], drives=("c",), sensors=("y1",)) is m3


# --------------------------------------------------------------------------- format 1.1


@pytest.mark.parametrize("build", [full_model, halves_model,
                                   lambda: _form_b(full_model(), "full"),
                                   lambda: _form_b(full_model(), "antisymmetric")])
def test_round_trip_of_the_new_fields_is_exact(tmp_path, build):
    m = build()
    path = tmp_path / "m.h5"
    write_model(m, path)
    back = read_model(path)
    assert model_fingerprint(back) == model_fingerprint(m)
    for a, b in zip(m.aero, back.aero):
        assert a.label == b.label and a.symmetry == b.symmetry
        for name in ("k", "Q_hh", "Q_hj", "x_j", "n_z", "n_y", "zone", "Q_hG", "Q_hG_y",
                     "Q_yG", "Q_yG_y", "Q_hc", "Q_yh", "Q_yc", "Q_yj"):
            va, vb = getattr(a, name), getattr(b, name)
            assert (va is None) == (vb is None), name
            if va is not None:
                np.testing.assert_array_equal(va, vb)
    with h5py.File(path, "r") as f:
        assert f.attrs["format_version"] == 1 and f.attrs["format_minor_version"] == 1
        for label in f["aero"]:
            g = f["aero"][label]
            assert g.attrs["symmetry"] in ("symmetric", "antisymmetric", "full")
            assert "Q_hj" in g or "Q_hG" in g  # what a format 1.0 reader requires


def test_format_1_0_file_reads_unchanged(tmp_path):
    """A file without the 1.1 attributes reads as before, with the same fingerprint."""
    m = replace(halves_model(), aero=(halves_model().aero[0],))
    path = tmp_path / "v10.h5"
    write_model(m, path)
    with h5py.File(path, "r+") as f:
        del f.attrs["format_minor_version"]
        for g in f["aero"].values():
            del g.attrs["symmetry"]
    back = read_model(path)
    assert back.aero[0].symmetry == "symmetric" and back.aero[0].n_y is None
    assert model_fingerprint(back) == model_fingerprint(m)


def test_antisymmetric_form_b_reads_as_zero_vertical_forcing_in_format_1_0(tmp_path):
    """A 1.0 reader sees the zero Q_hG written for it: no vertical response, as it should."""
    m = _form_b(full_model(), "antisymmetric")
    path = tmp_path / "a.h5"
    write_model(m, path)
    with h5py.File(path, "r") as f:
        assert np.all(f["aero/M0.50/Q_hG"][()] == 0)


@pytest.mark.parametrize("change, message", [
    (dict(symmetry="mirror"), "@symmetry: expected one of symmetric, antisymmetric, full"),
    (dict(symmetry="antisymmetric"), "n_z: must be zero in an antisymmetric set"),
    (dict(symmetry="symmetric"), "n_y: must be zero or absent in a symmetric set"),
    (dict(symmetry="antisymmetric", n_z=np.zeros(NJ), n_y=None), "n_y: required in an "
                                                                  "antisymmetric set"),
])
def test_bad_symmetry_data_refused(change, message):
    m = full_model()
    with pytest.raises(ModelError, match=message):
        replace(m, aero=(replace(m.aero[0], **change),))


def test_two_sets_at_one_mach_must_be_halves():
    m = halves_model()
    b, a = m.aero  # sorted: symmetric, then antisymmetric
    assert (b.symmetry, a.symmetry) == ("symmetric", "antisymmetric")
    with pytest.raises(ModelError, match="only a symmetric and an antisymmetric set may share"):
        replace(m, aero=(b, replace(b, label="again")))
    Q_hh = np.array(a.Q_hh)
    Q_hh[:, 0, 0] += 1.0  # antisymmetric set acting on symmetric mode 1
    with pytest.raises(ModelError, match="mode 1 has aerodynamic forces in both"):
        replace(m, aero=(replace(a, Q_hh=Q_hh), b))
    with pytest.raises(ModelError, match="need the same k table"):
        replace(m, aero=(replace(a, k=a.k * 1.01), b))


# --------------------------------------------------------------------------- spectra


@pytest.mark.parametrize("psd", [von_karman_lateral_psd, dryden_lateral_psd])
@pytest.mark.parametrize("scale", [150.0, 762.0])
def test_lateral_spectra_integrate_to_sigma_squared(psd, scale):
    sigma, V = 2.3, 120.0
    # w = (V/L) tan(u) maps (0, inf) onto (0, pi/2): a smooth, finite integrand
    f = lambda u: psd(V / scale * np.tan(u), sigma, scale, V) * V / scale / np.cos(u) ** 2  # noqa: E731
    val, err = integrate.quad(f, 0.0, np.pi / 2, epsabs=0, epsrel=1e-10, limit=400)
    assert abs(val / sigma**2 - 1) < PSD_TOL


def test_gust_psd_picks_the_axis_form_and_scale():
    w = np.linspace(0, 30, 50)
    g = ContinuousGust(spectrum="von-karman", scale_m=762.0, sigma_mps=1.0, angle_deg=90,
                       lateral_scale_m=300.0)
    np.testing.assert_array_equal(gust_psd(g, w, 100.0), von_karman_lateral_psd(w, 1, 300, 100))
    np.testing.assert_array_equal(gust_psd(replace(g, angle_deg=0), w, 100.0),
                                  von_karman_psd(w, 1, 762, 100))
    mix = gust_psd(replace(g, spectrum="dryden", angle_deg=30.0), w, 100.0)
    c, s = axis_weights(30.0)
    ref = c * c * dryden_psd(w, 1, 762, 100) + s * s * dryden_lateral_psd(w, 1, 300, 100)
    np.testing.assert_allclose(mix, ref, rtol=1e-15)
    # same scale: every axis has the transverse form (isotropic turbulence)
    iso = ContinuousGust(angle_deg=90.0)
    np.testing.assert_array_equal(gust_psd(iso, w, 100.0), gust_psd(ContinuousGust(), w, 100.0))


# --------------------------------------------------------------------------- OP4


@pytest.mark.parametrize("build", [full_model, lambda: _form_b(full_model(), "antisymmetric"),
                                   lambda: _form_b(full_model(), "full")])
def test_op4_round_trip_of_the_new_fields(tmp_path, build):
    from gustloads.interop import export_op4, import_nastran

    m = build()
    side = export_op4(m, tmp_path / "op4")
    back = import_nastran([tmp_path / "op4" / "model.op4"], side_file=side)
    a, b = m.aero[0], back.aero[0]
    assert b.symmetry == a.symmetry
    for name in ("Q_hh", "Q_hj", "n_z", "n_y", "Q_hG", "Q_hG_y", "Q_yG", "Q_yG_y", "Q_yj"):
        va, vb = getattr(a, name), getattr(b, name)
        assert (va is None) == (vb is None), name
        if va is not None:
            np.testing.assert_array_equal(va, vb)


def test_op4_export_refuses_two_halves_at_one_mach(tmp_path):
    from gustloads.interop import export_op4

    with pytest.raises(ModelError, match="export each half as its own model"):
        export_op4(halves_model(), tmp_path / "op4")
