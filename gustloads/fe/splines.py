"""Splines: structural grid motion -> box displacement and slope.

Two kinds, each mapping the g-set displacement vector (6 per grid, basic
axes) linearly to the displacement along each box normal at a point of the
box (force point or control point) and to its streamwise slope d/dx there:

* **surface** (Nastran SPLINE1 / SPLINE4, infinite-plate spline of Harder &
  Desmarais): in the plane of the CAERO1 panel, the grids' displacement
  normal to that plane is interpolated as
  w(x, y) = a0 + a1 x + a2 y + sum_i F_i r_i^2 ln r_i^2 with
  sum F_i = sum F_i x_i = sum F_i y_i = 0. The thin-plate spline (``tps``)
  is the same interpolant (its kernel r^2 ln r differs by a factor 2 that the
  F_i absorb), so both names give identical matrices. Linear motion of the
  plane, hence every rigid-body motion, is reproduced exactly.
* **beam** (SPLINE2 / SPLINE5): the grids are ordered along an axis; at a
  box point the six components are interpolated linearly along the axis and
  the point follows as rigidly attached, u = u_a(s) + theta(s) x (p - a(s)).
  Rigid-body motion is exact; the slope is the exact derivative along x
  (central difference of a quadratic in x).

The force transfer is the transpose (virtual work), so a rigid-motion-exact
spline preserves total force and moment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gustloads.errors import ModelError

SPLINE_KINDS = ("ips", "tps", "beam")

_FD_STEP = 1e-4
"""Central-difference step of the beam-spline slope, as a fraction of 1 m (exact for
the quadratic in x that the linear beam spline gives)."""


def _plane_axes(boxes_N: np.ndarray, boxes_span: np.ndarray):
    """Spline plane axes: e1 = basic x, e3 = mean box normal made normal to x."""
    ex = np.array([1.0, 0.0, 0.0])
    n = boxes_N.mean(axis=0)
    n = n - (n @ ex) * ex
    if np.linalg.norm(n) < 1e-9:
        raise ModelError("spline: the boxes' normals are streamwise")
    n /= np.linalg.norm(n)
    e2 = np.cross(n, ex)
    return ex, e2, n


def _kernel(r2: np.ndarray) -> np.ndarray:
    out = np.zeros_like(r2)
    pos = r2 > 0
    out[pos] = r2[pos] * np.log(r2[pos])
    return out


@dataclass(frozen=True)
class SplineRows:
    """Per box: rows over the g-set (6 ng) giving normal displacement and slope.

    Attributes
    ----------
    z_force, z_ctrl, slope : ndarray, shape (nb, 6 ng)
        Displacement along the box normal at the force point (25 % chord) and
        the control point (75 %), m per unit g-set DOF; d/dx of it at the
        control point.
    attach : ndarray of int, shape (nb,)
        Position (in the grid table) of the grid of the spline set nearest to
        each box force point (used to assign boxes to monitor stations).
    """

    z_force: np.ndarray
    z_ctrl: np.ndarray
    slope: np.ndarray
    attach: np.ndarray


def surface_spline(grid_xyz: np.ndarray, grid_pos: np.ndarray, n_g: int, force_pts,
                   ctrl_pts, normals, origin=None) -> SplineRows:
    """Infinite-plate spline of one panel.

    Parameters
    ----------
    grid_xyz : ndarray, shape (ns, 3)
        Positions of the spline set's grids (basic, m).
    grid_pos : ndarray of int, shape (ns,)
        Their positions in the g-set grid table.
    n_g : int
        Number of grids of the g-set (rows span 6 n_g DOFs).
    force_pts, ctrl_pts : ndarray, shape (nb, 3)
    normals : ndarray, shape (nb, 3)
        Box normals.

    Raises
    ------
    ModelError
        Fewer than 3 grids, or grids on one line in the spline plane (the
        linear part is then undetermined).
    """
    grid_xyz = np.asarray(grid_xyz, float)
    ns = grid_xyz.shape[0]
    if ns < 3:
        raise ModelError(f"surface spline: {ns} grids; at least 3 not on one line needed")
    ex, e2, n = _plane_axes(np.asarray(normals, float), None)
    o = grid_xyz.mean(axis=0) if origin is None else np.asarray(origin, float)

    def uv(p):
        d = np.asarray(p, float) - o
        return np.column_stack([d @ ex, d @ e2])

    sg = uv(grid_xyz)
    P = np.column_stack([np.ones(ns), sg])
    if np.linalg.matrix_rank(P, tol=1e-8 * max(1.0, np.abs(sg).max())) < 3:
        raise ModelError("surface spline: the grids lie on one line in the spline plane "
                         "(use a beam spline)")
    r2 = ((sg[:, None, :] - sg[None, :, :]) ** 2).sum(-1)
    A = np.block([[_kernel(r2), P], [P.T, np.zeros((3, 3))]])
    # C maps the grids' normal displacements w_s to the coefficients (F, a)
    rhs = np.vstack([np.eye(ns), np.zeros((3, ns))])
    try:
        C = np.linalg.solve(A, rhs)
    except np.linalg.LinAlgError as exc:
        raise ModelError(f"surface spline: singular system ({exc}); repeated grids?") \
            from exc

    def rows(p, deriv: bool):
        s = uv(p)
        d = s[:, None, :] - sg[None, :, :]
        r2p = (d**2).sum(-1)
        if not deriv:
            B = np.hstack([_kernel(r2p), np.column_stack([np.ones(len(s)), s])])
        else:
            dk = np.zeros_like(r2p)
            pos = r2p > 0
            dk[pos] = 2.0 * d[..., 0][pos] * (np.log(r2p[pos]) + 1.0)
            B = np.hstack([dk, np.column_stack([np.zeros(len(s)), np.ones(len(s)),
                                                np.zeros(len(s))])])
        return B @ C  # (nb, ns): w at p per w_s

    normals = np.asarray(normals, float)
    cosn = normals @ n  # box-normal component of a displacement along n
    # g-set rows: w_s = n . u_translation of each set grid
    W = np.zeros((ns, 6 * n_g))
    for i, g in enumerate(grid_pos):
        W[i, 6 * g:6 * g + 3] = n
    zf = cosn[:, None] * (rows(force_pts, False) @ W)
    zj = cosn[:, None] * (rows(ctrl_pts, False) @ W)
    sl = cosn[:, None] * (rows(ctrl_pts, True) @ W)
    return SplineRows(zf, zj, sl, _nearest(grid_xyz, grid_pos, force_pts))


def _nearest(grid_xyz, grid_pos, pts) -> np.ndarray:
    d = ((np.asarray(pts, float)[:, None, :] - grid_xyz[None, :, :]) ** 2).sum(-1)
    return np.asarray(grid_pos)[np.argmin(d, axis=1)]


def beam_spline(grid_xyz: np.ndarray, grid_pos: np.ndarray, n_g: int, force_pts,
                ctrl_pts, normals, axis=None) -> SplineRows:
    """Linear beam spline along ``axis`` (default: the grids' principal direction).

    Raises
    ------
    ModelError
        Fewer than 2 grids or two grids at the same axis station.
    """
    grid_xyz = np.asarray(grid_xyz, float)
    ns = grid_xyz.shape[0]
    if ns < 2:
        raise ModelError("beam spline: at least 2 grids needed")
    o = grid_xyz.mean(axis=0)
    if axis is None:
        _, _, vt = np.linalg.svd(grid_xyz - o)
        axis = vt[0]
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    s = (grid_xyz - o) @ axis
    order = np.argsort(s)
    s, gx, gp = s[order], grid_xyz[order], np.asarray(grid_pos)[order]
    if np.any(np.diff(s) <= 1e-9 * max(1.0, np.ptp(s))):
        raise ModelError("beam spline: two grids at the same station along the axis")

    def u_rows(p):
        """(nb, 3, 6 ng): translation of points p rigidly attached to the axis."""
        p = np.asarray(p, float)
        sp = np.clip((p - o) @ axis, s[0], s[-1])
        e = np.clip(np.searchsorted(s, sp, side="right") - 1, 0, ns - 2)
        t = (sp - s[e]) / (s[e + 1] - s[e])
        out = np.zeros((len(p), 3, 6 * n_g))
        for w, k in ((1 - t, e), (t, e + 1)):
            a = gx[k]  # node position; rigid arm from the node to p
            r = p - a
            for b in range(len(p)):
                g = 6 * gp[k[b]]
                out[b, :, g:g + 3] += w[b] * np.eye(3)
                # theta x r  ==  -[r]x theta
                rx = np.array([[0, -r[b, 2], r[b, 1]], [r[b, 2], 0, -r[b, 0]],
                               [-r[b, 1], r[b, 0], 0]])
                out[b, :, g + 3:g + 6] += w[b] * -rx
        return out

    normals = np.asarray(normals, float)

    def z_rows(p):
        return np.einsum("bc,bcg->bg", normals, u_rows(p))

    h = np.array([_FD_STEP, 0.0, 0.0])
    cp = np.asarray(ctrl_pts, float)
    slope = (z_rows(cp + h) - z_rows(cp - h)) / (2 * _FD_STEP)
    return SplineRows(z_rows(force_pts), z_rows(cp), slope,
                      _nearest(grid_xyz, grid_pos, force_pts))
