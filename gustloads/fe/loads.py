"""Monitor-station loads by force summation, and grid accelerations.

A station is a point P, its axes (columns of R: local x, y, z in basic), the
structural grids and the aerodynamic boxes on the side whose load it carries
(for the Loads Kernel / Nastran MONPNT1 stations: the outboard part). The
load is the resultant of the external forces on that part — inertia
-M_gg u'' of its grids and aerodynamic box forces — as force and moment
about P, in the station axes:

    F = sum f_i,   M = sum (m_i + (x_i - P) x f_i)

Per generalized coordinate this gives ``D2 = -S M_gg Phi_g`` (S the
summation rows of the station) and ``L_yj`` (load per unit upwash of box j,
per unit q); the model's ``Q_yj = -L_yj`` (see docs/own-aircraft.md for the
signs). D0 = D1 = 0: structural damping forces are internal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gustloads.errors import ModelError

COMPONENTS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
UNITS = {"F": "N", "M": "N*m"}


@dataclass(frozen=True)
class Station:
    """One monitor station.

    Attributes
    ----------
    name : str
    point : ndarray, shape (3,)
        Basic coordinates, m.
    axes : ndarray, shape (3, 3)
        Columns: the station's x, y, z axes in basic.
    grids : ndarray of int
        Positions (in the grid table) of the grids summed.
    boxes : ndarray of int
        Positions of the boxes summed.
    """

    name: str
    point: np.ndarray
    axes: np.ndarray
    grids: np.ndarray
    boxes: np.ndarray


def _cross_matrix(r: np.ndarray) -> np.ndarray:
    """[r]x with [r]x f = r x f, for each row of r: shape (n, 3, 3)."""
    z = np.zeros(len(r))
    return np.stack([np.stack([z, -r[:, 2], r[:, 1]], -1),
                     np.stack([r[:, 2], z, -r[:, 0]], -1),
                     np.stack([-r[:, 1], r[:, 0], z], -1)], 1)


def summation_rows(st: Station, grid_xyz: np.ndarray, grid_R: np.ndarray, n_g: int):
    """Rows (6, 6 n_g): station load per g-set force vector (each grid in its CD axes)."""
    S = np.zeros((6, 6 * n_g))
    if st.grids.size:
        r = grid_xyz[st.grids] - st.point
        X = _cross_matrix(r)
        for k, g in enumerate(st.grids):
            R = grid_R[g]
            S[0:3, 6 * g:6 * g + 3] = R
            S[3:6, 6 * g:6 * g + 3] = X[k] @ R
            S[3:6, 6 * g + 3:6 * g + 6] = R
    Rl = np.kron(np.eye(2), st.axes.T)  # basic -> station axes, force and moment
    return Rl @ S


def box_arms(st: Station, force_pts: np.ndarray, normals: np.ndarray, nj: int) -> np.ndarray:
    """Rows (6, nj): station load per unit force (N) along each box normal."""
    a = np.zeros((6, nj))
    b = st.boxes
    if b.size:
        r = force_pts[b] - st.point
        a[0:3, b] = normals[b].T
        a[3:6, b] = np.cross(r, normals[b]).T
    return np.kron(np.eye(2), st.axes.T) @ a


def station_rows(stations, components, grid_xyz, grid_R, Mgg, phi_g, force_pts, normals):
    """Output rows of the stations: names, units, D2 (ny, n) and box arms (ny, nj).

    Parameters
    ----------
    components : sequence of str
        From :data:`COMPONENTS`.
    phi_g : ndarray, shape (6 n_g, n)
        Modes on the g-set (each grid's CD axes).

    Raises
    ------
    ModelError
        An unknown component name.
    """
    bad = [c for c in components if c not in COMPONENTS]
    if bad:
        raise ModelError(f"monitor stations: unknown component(s) {bad}; known "
                         f"{list(COMPONENTS)}")
    n_g = grid_xyz.shape[0]
    nj = force_pts.shape[0]
    inertia = -(Mgg @ phi_g)  # g-set inertia force per unit modal acceleration
    names, units, d2, arms = [], [], [], []
    for st in stations:
        S = summation_rows(st, grid_xyz, grid_R, n_g)
        A = box_arms(st, force_pts, normals, nj)
        for c in components:
            i = COMPONENTS.index(c)
            names.append(f"{st.name}_{c}")
            units.append(UNITS[c[0]])
            d2.append(S[i] @ inertia)
            arms.append(A[i])
    n = phi_g.shape[1]
    ny = len(names)
    return (names, units, np.array(d2).reshape(ny, n), np.array(arms).reshape(ny, nj))
