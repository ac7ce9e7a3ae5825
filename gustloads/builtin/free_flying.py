"""A synthetic free-flying aircraft with six rigid-body modes, as exported by FE codes.

The model imitates what users bring from Nastran or Loads Kernel: mass-normalised
modes with six rigid-body modes (surge, sway, heave, roll, pitch, yaw) whose
stiffness is round-off of either sign, full-span aerodynamics (wing, horizontal
tail, fin) with lateral rigid modes, a k table from 0 whose rigid translation
columns carry small non-zero entries, and wing-root loads by force summation.

Aerodynamics are strip theory on boxes with R. T. Jones' approximation of
Theodorsen's function: a box j with area S_j, lift slope a_j, normal
displacement h_jn and slope alpha_jn per mode n takes the normal force

    F_j = q S_j a_j C(p) (alpha_j xi - (p/L) h_j xi + w_j / V),   p = i k,

so Q_hh = sum_j S_j a_j C(p) h_j (p h_j / L - alpha_j)^T and Q_hj = S_j a_j C(p) h_j
with the code's conventions (``gustloads.solver``). Every draw uses a seeded
``numpy.random.default_rng``; :func:`free_flying_model` is pure.
"""

from __future__ import annotations

import numpy as np

from gustloads.model import AeroSet, Model, Outputs, Structure

RIGID_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
ELASTIC = (("wing bending 1", 2.1), ("wing bending anti 1", 3.4), ("wing torsion 1", 9.0),
           ("fuselage bending 1", 6.5), ("fin bending 1", 5.2), ("wing bending 2", 11.0),
           ("wing torsion anti 1", 12.5), ("tail bending 1", 15.0))
"""Elastic modes and their frequencies, Hz."""
ZETA = 0.02
L_REF = 1.0
"""Reference length (semichord), m: k = w L / V."""
SEMISPAN, CHORD, X_WING, X_EA_FRAC = 10.0, 2.0, 6.0, 0.4
X_CG = 8.3


def _jones(p):
    """R. T. Jones' approximation of Theodorsen's function at p = i k."""
    return 1.0 - 0.165 * p / (p + 0.0455) - 0.335 * p / (p + 0.3)


def _boxes(tail_lift: float = 1.0):
    """Box centres (x, y, z), areas, lift slopes and normals ('z' or 'y')."""
    rows = []
    ys = (np.arange(20) + 0.5) / 20 * SEMISPAN
    for side in (1.0, -1.0):
        for y in ys:
            for c in (0.125, 0.375, 0.625, 0.875):  # four chordwise strips
                rows.append((X_WING + c * CHORD, side * y, 0.0, CHORD / 4 * SEMISPAN / 20,
                             2 * np.pi, "z"))
        for y in (np.arange(6) + 0.5) / 6 * 3.5:
            for c in (0.25, 0.75):
                rows.append((19.0 + c * 1.6, side * y, 4.0, 0.8 * 3.5 / 6, 4.0 * tail_lift,
                             "z"))
    for z in (np.arange(6) + 0.5) / 6 * 3.0:
        for c in (0.25, 0.75):
            rows.append((18.5 + c * 2.5, 0.0, 1.0 + z, 1.25 * 0.5, 3.5, "y"))
    x, y, z, S, a, nrm = map(np.array, zip(*rows))
    return x.astype(float), y.astype(float), z.astype(float), S.astype(float), \
        a.astype(float), nrm


def _mass_points():
    """Lumped masses (x, y, z, m): wing strips, fuselage, tail, fin."""
    pts = []
    for side in (1.0, -1.0):
        for y in (np.arange(10) + 0.5) / 10 * SEMISPAN:
            for c, share in ((0.25, 0.6), (0.6, 0.4)):
                pts.append((X_WING + c * CHORD, side * y, 0.0, 120.0 * share * (1.3 - y / 20)))
        for y in (1.0, 2.5):
            pts.append((19.8, side * y, 4.0, 40.0))
    for x in np.linspace(0.5, 16.5, 12):
        pts.append((x, 0.0, 0.0, 350.0))
    for z in (1.5, 3.0):
        pts.append((20.0, 0.0, z, 60.0))
    return tuple(np.array(v, float) for v in zip(*pts))


def _shapes(x, y, z):
    """Displacements (ux, uy, uz) and slopes dz/dx (vertical) and dy/dx (lateral) per mode.

    Returns arrays of shape (points, modes): rigid modes first (about the CG),
    then :data:`ELASTIC`.
    """
    npt = x.size
    n = 6 + len(ELASTIC)
    ux, uy, uz = (np.zeros((npt, n)) for _ in range(3))
    ax, ay = np.zeros((npt, n)), np.zeros((npt, n))  # dz/dx and dy/dx of the motion
    dx, dy, dz = x - X_CG, y, z
    ux[:, 0] = 1.0
    uy[:, 1] = 1.0
    uz[:, 2] = 1.0
    uy[:, 3], uz[:, 3] = -dz, dy  # roll about +x
    ux[:, 4], uz[:, 4], ax[:, 4] = dz, -dx, -1.0  # pitch nose up about +y: dz/dx = -1
    ux[:, 5], uy[:, 5], ay[:, 5] = -dy, dx, 1.0  # yaw nose left about +z
    wing = (np.abs(z) < 0.5) & (np.abs(y) > 0.9)
    eta = np.clip((np.abs(y) - 0.9) / (SEMISPAN - 0.9), 0, 1)
    x_ea = X_WING + X_EA_FRAC * CHORD
    fus = np.abs(y) <= 0.9
    tail = z > 3.5
    fin = (z > 0.9) & (np.abs(y) < 1e-9) & ~tail
    for m, (name, _) in enumerate(ELASTIC):
        j = 6 + m
        if name == "wing bending 1":
            uz[wing, j] = eta[wing] ** 2
        elif name == "wing bending anti 1":
            uz[wing, j] = np.sign(y[wing]) * eta[wing] ** 2
        elif name == "wing bending 2":
            uz[wing, j] = eta[wing] ** 2 - 1.8 * eta[wing] ** 3
        elif name == "wing torsion 1":
            uz[wing, j], ax[wing, j] = -(x[wing] - x_ea) * eta[wing], -eta[wing]
        elif name == "wing torsion anti 1":
            s = np.sign(y[wing]) * eta[wing]
            uz[wing, j], ax[wing, j] = -(x[wing] - x_ea) * s, -s
        elif name == "fuselage bending 1":
            u = ((x - X_CG) / 14.0) ** 2
            uz[fus | tail | fin, j] = u[fus | tail | fin]
            ax[fus | tail | fin, j] = (2 * (x - X_CG) / 14.0**2)[fus | tail | fin]
        elif name == "fin bending 1":
            uy[fin | tail, j] = ((z[fin | tail] - 1.0) / 3.0) ** 2
        elif name == "tail bending 1":
            uz[tail, j] = (np.abs(y[tail]) / 3.5) ** 2
    return ux, uy, uz, ax, ay


def free_flying_model(n_k: int = 32, k_max: float = 8.0, rigid_frequency_hz=None,
                      rigid_q0: float = 1e-8, tail_lift: float = 1.0, seed: int = 0,
                      name: str = "free-flying") -> Model:
    """Build the free-flying model.

    Parameters
    ----------
    n_k : int
        Tabulated reduced frequencies, from 0 to ``k_max`` (denser at small k).
    k_max : float
    rigid_frequency_hz : sequence of 6 floats, optional
        Signed rigid-body "frequencies" (sign of K), Hz; default round-off of both
        signs between 1e-7 and 1e-5 Hz.
    rigid_q0 : float
        Relative size of the spurious entries in the rigid translation columns of
        Q_hh (all k), as DLM tables carry them.
    tail_lift : float
        Factor on the horizontal tail's lift slope (0: no tail, unstable in pitch).
    seed : int

    Returns
    -------
    Model
        Modes: :data:`RIGID_NAMES` then :data:`ELASTIC`, mass-normalised (M = I).
    """
    rng = np.random.default_rng(seed)
    xm, ym, zm, mm = _mass_points()
    xb, yb, zb, S, a, nrm = _boxes(tail_lift)
    ux, uy, uz, _, _ = _shapes(xm, ym, zm)
    n = ux.shape[1]
    # M-orthonormal modes (Gram-Schmidt in the mass inner product; rigid first)
    Mfull = (ux.T * mm) @ ux + (uy.T * mm) @ uy + (uz.T * mm) @ uz
    Lc = np.linalg.cholesky(Mfull)
    T = np.linalg.inv(Lc).T  # shapes @ T are M-orthonormal, lower-triangular mixing
    M = np.eye(n)
    sgn = np.array([1, -1, -1, 1, 1, -1])
    if rigid_frequency_hz is None:
        rigid_frequency_hz = sgn * np.array([3e-6, 1e-5, 2e-7, 4e-6, 1e-7, 7e-6])
    fr = np.asarray(rigid_frequency_hz, float)
    kr = np.sign(fr) * (2 * np.pi * fr) ** 2
    ke = (2 * np.pi * np.array([f for _, f in ELASTIC])) ** 2
    K = np.diag(np.concatenate([kr, ke]))
    B = np.diag(np.concatenate([np.zeros(6), 2 * ZETA * np.sqrt(ke)]))
    names = RIGID_NAMES + tuple(nm for nm, _ in ELASTIC)

    bx, by, bz, bax, bay = _shapes(xb, yb, zb)
    vert = nrm == "z"
    h = np.where(vert[:, None], bz, by) @ T  # normal displacement per (orthonormal) mode
    al = -np.where(vert[:, None], bax, bay) @ T  # incidence: minus the slope
    k = np.concatenate([[0.0], np.geomspace(0.01, k_max, n_k - 1)])
    p = 1j * k[:, None, None]
    C = _jones(p)
    Sa = S * a
    Q_hh = C * np.einsum("j,jm,kjn->kmn", Sa, h, p * h[None] / L_REF - al[None])
    scale = np.abs(Q_hh[0]).max()  # the steady (k = 0) entries
    # round-off entries in the rigid translation columns, of both signs, at every k
    Q_hh[:, :, :3] += rigid_q0 * scale * rng.standard_normal((1, n, 3))
    n_z = np.where(vert, 1.0, 0.0)  # vertical gust: the fin sees none
    Q_hj = (C * (Sa[None, None, :] * h.T[None]))

    # wing-root loads (right and left) by force summation, about the root at y = +-0.9
    x_ea = X_WING + X_EA_FRAC * CHORD
    out_names, D2rows, Qrows, Qjrows, D0rows = [], [], [], [], []
    mux, muy, muz, _, _ = _shapes(xm, ym, zm)
    muz = muz @ T
    for side, tag in ((1.0, "right"), (-1.0, "left")):
        wb = (side * yb > 0.9) & vert & (np.abs(zb) < 0.5)
        wm = (side * ym > 0.9) & (np.abs(zm) < 0.5)
        for kind in ("shear", "bending", "torsion"):
            arm_b = {"shear": np.ones_like(yb), "bending": side * yb - 0.9,
                     "torsion": -(xb - x_ea)}[kind] * wb
            arm_m = {"shear": np.ones_like(ym), "bending": side * ym - 0.9,
                     "torsion": -(xm - x_ea)}[kind] * wm
            out_names.append(f"{tag}_root_{kind}")
            D2rows.append(-(arm_m * mm) @ muz)  # inertia -m u''
            D0rows.append(np.zeros(n))
            Qrows.append(C[:, 0] * np.einsum("j,jn->n", arm_b * Sa, al)[None]
                         - C[:, 0] * np.einsum("j,jn->n", arm_b * Sa, h)[None] * p[:, 0] / L_REF)
            Qjrows.append(-C[:, 0] * (arm_b * Sa)[None])
    # rigid displacement outputs (drift), an accelerometer and an elastic deflection
    iz_tip = int(np.argmax(ym))
    unit = np.eye(n)
    rig = np.zeros(n)
    rig[:6] = muz[iz_tip, :6]
    extra = [("cg_heave", "m", unit[2] @ T),  # vertical displacement of the CG
             ("yaw_angle", "rad", unit[5] @ T),
             ("tip_deflection_rel", "m", muz[iz_tip] - rig)]  # less the rigid motion
    ny_l = len(out_names)
    ny = ny_l + len(extra) + 1
    D0 = np.zeros((ny, n))
    D2 = np.zeros((ny, n))
    D2[:ny_l] = np.array(D2rows)
    for i, (_, _, row) in enumerate(extra):
        D0[ny_l + i] = row
    D2[-1] = muz[iz_tip]  # tip acceleration
    Q_yh = np.zeros((k.size, ny, n), complex)
    Q_yh[:, :ny_l] = np.stack(Qrows, axis=1)
    Q_yj = np.zeros((k.size, ny, xb.size), complex)
    Q_yj[:, :ny_l] = np.stack(Qjrows, axis=1)
    names_y = tuple(out_names) + tuple(e[0] for e in extra) + ("tip_acc",)
    units = ("N",) + ("N m",) * 2 + ("N",) + ("N m",) * 2 + ("m", "rad", "m", "m/s^2")
    aero = AeroSet(label="M0.20", mach=0.2, k=k, Q_hh=Q_hh, Q_hj=Q_hj, x_j=xb, n_z=n_z,
                   Q_yh=Q_yh, Q_yj=Q_yj)
    return Model(name=name, reference_length=L_REF,
                 structure=Structure(M, B, K, mode_names=names), aero=(aero,),
                 outputs=Outputs(names=names_y, units=units, D0=D0, D1=np.zeros((ny, n)),
                                 D2=D2),
                 gust_reference_x=X_WING)
