"""The Loads Kernel DC3 tutorial model through build-fe (examples/dc3, BSD-3-Clause).

Reference values are Loads Kernel's own output of the tutorial
(doc/tutorials/gust_time_domain.ipynb): mass, CG and the modal frequencies of
mass case M3 computed from the same KGG/MGG/GM.
"""

from pathlib import Path

import numpy as np
import pytest

from gustloads.fe.bdf import read_bdf, read_bdfs
from gustloads.fe.loads import Station, station_rows
from gustloads.fe.modes import compute_modes
from gustloads.fe.structure import (
    coords_from_bulk,
    dof_sets,
    grids_from_bulk,
    read_mtx_h5,
    read_uset_op2,
    reduce_structure,
)

DC3 = Path(__file__).resolve().parents[2] / "examples" / "dc3"

LK_MASS = 11883.983
LK_CG = (8.62280419, 5.43474355e-08, 3.11704131e-01)
LK_FREQ_HZ = (3.13716140, 4.68251648, 7.20798842, 7.88159198, 8.33703334, 8.49130434,
              9.88499185, 12.5695152, 15.3520000, 17.0224904, 17.1353125, 18.4415883,
              25.3323405, 25.3529787, 26.8433851, 28.1886245, 32.0724571, 32.4562324,
              35.1081211, 35.2877859)
FREQ_RTOL = 1e-6
"""Same matrices, same eigenproblem: the frequencies agree to the 9 digits Loads Kernel
prints (measured 3.2e-9); 1e-6 leaves room for LAPACK differences."""
MASS_RTOL = 1e-9
EQUILIBRIUM_TOL = 1e-8
"""Resultant of a self-equilibrated load set, relative to the sum of |forces|."""


@pytest.fixture(scope="module")
def dc3():
    b = read_bdf(DC3 / "fem" / "structure_only.bdf")
    co = coords_from_bulk(b)
    g = grids_from_bulk(b, co)
    sets = dof_sets(b, g, read_uset_op2(DC3 / "fem" / "uset.op2"))
    m = read_mtx_h5(DC3 / "fem" / "SOL103_M3.mtx.h5")
    st = reduce_structure(g, sets, m["KGG"], m["MGG"], m["GM"])
    md = compute_modes(st, n_elastic=20, rigid=("surge", "sway", "heave", "roll", "pitch",
                                                 "yaw"))
    return b, st, md


def test_dc3_dof_sets_from_rbe2_match_uset(dc3):
    b, st, md = dc3
    assert st.grids.n == 278 and st.K.shape == (498, 498)


def test_dc3_mass_and_cg_match_loads_kernel(dc3):
    _, _, md = dc3
    assert md.mass == pytest.approx(LK_MASS, rel=MASS_RTOL)
    assert np.allclose(md.cg, LK_CG, rtol=0, atol=1e-7)


def test_dc3_modal_frequencies_match_loads_kernel(dc3):
    _, _, md = dc3
    f = md.freq_hz[md.n_rigid:]
    assert np.abs(f / np.array(LK_FREQ_HZ) - 1).max() < FREQ_RTOL
    assert md.rigid_roots_hz.size == 6 and np.abs(md.rigid_roots_hz).max() < 1e-4


def test_dc3_modes_mass_normalised_and_orthogonal(dc3):
    _, st, md = dc3
    n = md.phi.shape[1]
    assert np.abs(md.phi.T @ st.M @ md.phi - np.eye(n)).max() < 1e-9
    w2 = (2 * np.pi * md.freq_hz) ** 2
    assert np.abs(md.phi.T @ st.K @ md.phi - np.diag(w2)).max() < 1e-6 * w2.max()


def _station(st, grids, name="S"):
    return Station(name, np.array([8.0, 0.0, 0.2]), np.eye(3), np.asarray(grids),
                   np.zeros(0, int))


def test_rigid_acceleration_gives_mass_times_acceleration(dc3):
    _, st, md = dc3
    phi_g = st.T @ md.phi
    bm = read_bdfs([DC3 / "fem" / "export_monitoring-stations.csv"])
    wing = st.grids.index(bm.by_id("SET1")[64090001].id_list(1))  # WR01: right wing
    whole = np.arange(st.grids.n)
    comps = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    names, _, D2, _ = station_rows([_station(st, whole, "ALL"), _station(st, wing, "WR01")],
                                   comps, st.grids.xyz, st.grids.Rcd, st.Mgg, phi_g,
                                   np.zeros((0, 3)), np.zeros((0, 3)))
    heave = md.names.index("heave")
    amp = (phi_g[2::6, heave]).mean()  # 1 m/s^2 of heave = 1/amp modal acceleration
    Mgg = st.Mgg
    wing_mass = sum(Mgg[6 * g + 2, 6 * g + 2] for g in wing)
    fz_all = D2[names.index("ALL_Fz"), heave] / amp
    fz_wing = D2[names.index("WR01_Fz"), heave] / amp
    assert fz_all == pytest.approx(-LK_MASS, rel=MASS_RTOL)
    assert fz_wing == pytest.approx(-wing_mass, rel=MASS_RTOL)
    assert wing_mass == pytest.approx(2638.172, abs=1e-3)


def test_free_free_elastic_loads_sum_to_zero(dc3):
    _, st, md = dc3
    phi_g = st.T @ md.phi
    whole = np.arange(st.grids.n)
    comps = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    _, _, D2, _ = station_rows([_station(st, whole)], comps, st.grids.xyz, st.grids.Rcd,
                               st.Mgg, phi_g, np.zeros((0, 3)), np.zeros((0, 3)))
    elastic = D2[:, md.n_rigid:]
    scale = np.abs(st.Mgg @ phi_g[:, md.n_rigid:]).sum(0)  # sum of |inertia forces|
    assert np.abs(elastic / scale).max() < EQUILIBRIUM_TOL
    # one wing alone is not in equilibrium: the same rows there are far from zero
    bm = read_bdfs([DC3 / "fem" / "export_monitoring-stations.csv"])
    wing = st.grids.index(bm.by_id("SET1")[64090001].id_list(1))
    _, _, Dw, _ = station_rows([_station(st, wing)], comps, st.grids.xyz, st.grids.Rcd,
                               st.Mgg, phi_g, np.zeros((0, 3)), np.zeros((0, 3)))
    assert np.abs(Dw[:, md.n_rigid:] / scale).max() > 1e-2


SPEC = DC3 / "dc3.yaml"
QUICK = {"aero.k": [0.0, 0.4], "monitors.stations": ["WR01", "WR09"]}
"""A quick build (2 k values, 2 stations): the same files, code paths and checks."""


@pytest.fixture(scope="module")
def quick_build():
    pytest.importorskip("panelaero")
    from gustloads.fe.build import build_fe

    return build_fe(SPEC, overrides=QUICK)


@pytest.mark.slow  # two panelaero builds (~30 s); the fast tier keeps the DC3 structure checks
def test_dc3_second_build_has_the_same_fingerprint(quick_build, tmp_path):
    from gustloads.fe.build import build_fe
    from gustloads.model.hdf5 import model_fingerprint, read_model, write_model

    model, rep = quick_build
    again, _ = build_fe(SPEC, overrides=QUICK)
    assert model_fingerprint(again) == model_fingerprint(model)
    write_model(model, tmp_path / "dc3.h5")
    assert model_fingerprint(read_model(tmp_path / "dc3.h5")) == model_fingerprint(model)
    assert rep.reference_max_rel < FREQ_RTOL


@pytest.mark.slow  # needs the quick build above; test_fe_lattice keeps the DLM's lift check
def test_dc3_aero_lift_and_wing_root_aero_load(quick_build):
    model, _ = quick_build
    a = model.aero[0]
    h, p = model.structure.mode_names.index("heave"), model.structure.mode_names.index("pitch")
    # mass-normalised rigid modes: heave 1/sqrt(m) m, pitch 1/sqrt(I_yy) rad
    heave, pitch = 1 / np.sqrt(LK_MASS), 1 / np.sqrt(140925.492)
    lift_per_rad = -a.Q_hh[0, h, p].real / (heave * pitch)
    cla = lift_per_rad / 91.7  # the JCL's A_ref
    assert 4.5 < cla < 6.0  # wing (AR 9.2) and tail at Mach 0.27, DLM: 5.3 /rad measured
    # the wing-root station's aero Fz for unit pitch is part of the total lift
    names = model.outputs.names
    fz = a.Q_yh[0, names.index("WR01_Fz"), p].real / pitch
    assert 0.3 < fz / lift_per_rad < 0.5  # one wing of (two wings + tail)


def test_op4_and_a_set_matrices_give_the_same_modes(dc3, tmp_path):
    """KGG/MGG/GM from a binary OP4, and KAA/MAA of the f-set with its a_set list."""
    from gustloads.fe.build import _a_set_structure
    from gustloads.fe.spec import Spec
    from gustloads.fe.structure import read_matrices
    from gustloads.op4 import write_op4

    b, st, md = dc3
    m = read_mtx_h5(DC3 / "fem" / "SOL103_M3.mtx.h5")
    write_op4(tmp_path / "g.op4", {"KGG": m["KGG"], "MGG": m["MGG"], "GM": m["GM"]},
              binary=True, precision="double")
    o = read_matrices(tmp_path / "g.op4", ["KGG", "MGG", "GM"])
    assert all(np.array_equal(o[k], m[k]) for k in o)
    sets = dof_sets(b, st.grids)
    keep = sets.n
    write_op4(tmp_path / "a.op4", {"KAA": st.K, "MAA": st.M}, binary=True, precision="double")
    a_set = [[int(st.grids.ids[d // 6]), str(d % 6 + 1)] for d in keep]
    spec = Spec({}, {}, "spec.yaml", tmp_path)
    sa = _a_set_structure(spec, st.grids, tmp_path / "a.op4", tmp_path / "a.op4", "KAA", "MAA",
                          a_set)
    mda = compute_modes(sa, n_elastic=20, rigid=(), free_free=True)
    assert np.abs(mda.freq_hz / md.freq_hz[md.n_rigid:] - 1).max() < FREQ_RTOL


def test_uset_disagreeing_with_rbe2_is_refused(dc3):
    from gustloads.errors import ModelError

    b, st, _ = dc3
    u = read_uset_op2(DC3 / "fem" / "uset.op2").copy()
    u[6 * 5 + 2] ^= 3  # swap the m and a flags of one DOF
    with pytest.raises(ModelError, match=r"USET and the RBE2 cards disagree on grid \d+ "
                                         r"component 3"):
        dof_sets(b, st.grids, u)


def test_uset_alone_gives_the_dof_map(dc3):
    from gustloads.fe.bdf import Bulk

    b, st, _ = dc3
    grids_only = Bulk(cards={"GRID": b.get("GRID")})
    sets = dof_sets(grids_only, st.grids, read_uset_op2(DC3 / "fem" / "uset.op2"))
    assert np.array_equal(sets.m, dof_sets(b, st.grids).m) and sets.m.size == 1170
