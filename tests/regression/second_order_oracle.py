"""An independent closed-loop path (seed Eqs. 4-5): the oracle of the first-order assembly.

Kept with the tests: the library solves closed loops only through
:func:`gustloads.control.assemble` (seed Eqs. 7-13); this second-order
formulation is written separately so that the two can check each other.
"""

import numpy as np

from gustloads.control import ControlLaw
from gustloads.errors import SolveError
from gustloads.model import Model


def second_order_frf(model: Model, law: ControlLaw, ia, omega, q: float, V: float):
    """Independent closed-loop path of seed Eqs. (4)-(5), for cross-checks.

    delta = T_ch(s) xi + T_cw(s) w_G is formed from transfer functions evaluated
    directly (polynomials of the actuators, the controller's transfer matrix),
    then (M s^2 + B s + K + q Q_hh + (M_hc s^2 + q Q_hc) T_ch) xi
    = -(q/V) Q_hG w_G - (M_hc s^2 + q Q_hc) T_cw w_G is solved for xi. (The
    seed's Eq. 5 omits the 1/q on the M_hc term; this is the consistent form.)

    Returns
    -------
    xi : ndarray, shape (nf, n), per unit gust velocity
    delta : ndarray, shape (nf, nc)
    """
    st = model.structure
    out = model.outputs
    n = st.n
    s = 1j * np.asarray(omega, float)
    nf = s.size
    surfaces = tuple(model.controls.names)
    nc = len(surfaces)
    # actuator transfer T_act (nf, nc, n_up): delta = T_act u_p
    T_act = np.zeros((nf, nc, len(law.actuators)), complex)
    for j, act in enumerate(law.actuators):
        tf = np.polyval(act.num, s) / np.polyval(act.den, s)
        for surf, g in zip(act.surfaces, act.scale or (1.0,) * len(act.surfaces)):
            T_act[:, surfaces.index(surf), j] = g * tf
    # controller and gains: u_p = K(s) y_p
    Kc = law.controller.freqresp(s)  # (nf, n_yc, n_uc)
    ny_c = Kc.shape[1]
    loop = np.eye(ny_c) - Kc @ law.G_cc
    yc_from_yp = np.linalg.solve(loop, Kc @ law.G_cp)
    K = law.G_pp + law.G_pc @ yc_from_yp  # (nf, n_up, n_yp)
    # sensors y_p = C_xi xi + C_d delta + C_g w (accelerations as s^2 xi)
    nyp = len(law.sensors)
    C_xi = np.zeros((nf, nyp, n), complex)
    C_dl = np.zeros((nf, nyp, nc), complex)
    C_g = np.zeros((nf, nyp), complex)
    names = tuple(out.names)
    for r, sname in enumerate(law.sensors):
        if sname in names:
            i = names.index(sname)
            C_xi[:, r] = out.D0[i] + s[:, None] * out.D1[i] + (s**2)[:, None] * out.D2[i]
            if ia.Q_yh is not None:
                C_xi[:, r] += q * ia.Q_yh[:, i]
            if out.D2c is not None:
                C_dl[:, r] += (s**2)[:, None] * out.D2c[i]
            if ia.Q_yc is not None:
                C_dl[:, r] += q * ia.Q_yc[:, i]
            if ia.Q_yG is not None:
                C_g[:, r] = (q / V) * ia.Q_yG[:, i]
        else:
            surf, _, what = sname.rpartition(".")
            p = {"delta": 0, "rate": 1, "acc": 2}[what]
            C_dl[:, r, surfaces.index(surf)] = s**p
    TK = T_act @ K  # (nf, nc, nyp)
    lhs = np.eye(nc) - TK @ C_dl
    T_ch = np.linalg.solve(lhs, TK @ C_xi)
    T_cw = np.linalg.solve(lhs, (TK @ C_g[..., None]))[..., 0]
    Mhc = model.controls.M_hc
    F = Mhc[None] * (s**2)[:, None, None] + q * ia.Q_hc  # (nf, n, nc)
    Zs = ((s**2)[:, None, None] * st.M_hh + s[:, None, None] * st.B_hh + st.K_hh
          + q * ia.Q_hh + F @ T_ch)
    rhs = -(q / V) * ia.Q_hG - (F @ T_cw[..., None])[..., 0]
    try:
        xi = np.linalg.solve(Zs, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError as exc:
        raise SolveError(f"second-order closed loop: singular system ({exc})") from exc
    delta = (T_ch @ xi[..., None])[..., 0] + T_cw
    return xi, delta
