"""build-fe splines: rigid-body motion exact, force and moment of a uniform pressure kept."""

import numpy as np
import pytest

from gustloads.fe.splines import beam_spline, surface_spline

RIGID_TOL = 1e-10
"""Rigid motion must be reproduced to round-off (m per m of motion)."""
RESULTANT_TOL = 1e-9
"""Relative error of the force and moment resultants moved to the grids."""


def _plate():
    rng = np.random.default_rng(7)
    # three spanwise lines of grids (leading edge, beam, trailing edge) on a dihedral plane
    y = np.linspace(0.0, 10.0, 11)
    x = np.concatenate([np.full(11, 1.0), np.full(11, 1.8), np.full(11, 3.0)]) + 0.1 * np.tile(y, 3)
    yy = np.tile(y, 3)
    dihedral = np.deg2rad(5.0)
    xyz = np.column_stack([x, yy * np.cos(dihedral), yy * np.sin(dihedral)])
    n = np.array([0.0, -np.sin(dihedral), np.cos(dihedral)])
    # box points in the plane
    s = rng.uniform(0.5, 9.5, 40)
    c = rng.uniform(0.0, 1.0, 40)
    pts = np.column_stack([1.0 + 0.1 * s + 2.0 * c, s * np.cos(dihedral), s * np.sin(dihedral)])
    ctrl = pts + np.array([0.3, 0.0, 0.0])
    return xyz, pts, ctrl, np.tile(n, (40, 1))


def _rigid_g(xyz, t, th, o):
    g = np.zeros((len(xyz), 6))
    g[:, :3] = t + np.cross(th, xyz - o)
    g[:, 3:] = th
    return g.ravel()


@pytest.mark.parametrize("kind", ["ips", "beam"])
def test_rigid_body_motion_is_exact(kind):
    xyz, pts, ctrl, N = _plate()
    ng = len(xyz)
    f = surface_spline if kind == "ips" else beam_spline
    r = f(xyz, np.arange(ng), ng, pts, ctrl, N)
    o = np.array([2.0, 1.0, -0.5])
    for t, th in [((0.1, -0.2, 1.0), (0, 0, 0)), ((0, 0, 0), (0.3, 0, 0)),
                  ((0, 0, 0), (0, 0.2, 0)), ((0.5, 0.1, -0.3), (0.1, -0.2, 0.05))]:
        t, th = np.array(t, float), np.array(th, float)
        u = _rigid_g(xyz, t, th, o)
        exact_f = np.einsum("ij,ij->i", N, t + np.cross(th, pts - o))
        exact_j = np.einsum("ij,ij->i", N, t + np.cross(th, ctrl - o))
        exact_s = N @ np.cross(th, [1.0, 0.0, 0.0])
        assert np.abs(r.z_force @ u - exact_f).max() < RIGID_TOL
        assert np.abs(r.z_ctrl @ u - exact_j).max() < RIGID_TOL
        assert np.abs(r.slope @ u - exact_s).max() < 1e-7  # beam: central difference


@pytest.mark.parametrize("kind", ["ips", "beam"])
def test_uniform_pressure_force_and_moment_preserved(kind):
    xyz, pts, ctrl, N = _plate()
    ng = len(xyz)
    f = surface_spline if kind == "ips" else beam_spline
    r = f(xyz, np.arange(ng), ng, pts, ctrl, N)
    area = np.random.default_rng(3).uniform(0.1, 0.5, len(pts))
    fb = 2500.0 * area  # uniform pressure: force along each box normal
    Fg = (r.z_force.T @ fb).reshape(ng, 6)  # virtual work: grid forces and moments
    F_box = (fb[:, None] * N).sum(0)
    M_box = np.cross(pts, fb[:, None] * N).sum(0)
    F_grid = Fg[:, :3].sum(0)
    M_grid = (np.cross(xyz, Fg[:, :3]) + Fg[:, 3:]).sum(0)
    scale = np.abs(fb).sum()
    assert np.abs(F_grid - F_box).max() < RESULTANT_TOL * scale
    assert np.abs(M_grid - M_box).max() < RESULTANT_TOL * scale * 10.0


def test_surface_spline_refuses_grids_on_one_line():
    from gustloads.errors import ModelError

    xyz, pts, ctrl, N = _plate()
    line = xyz[:11]
    line = np.column_stack([np.full(11, 1.0), line[:, 1], line[:, 2]])
    with pytest.raises(ModelError, match="one line"):
        surface_spline(line, np.arange(11), 11, pts, ctrl, N)
