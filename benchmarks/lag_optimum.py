"""Is the rational fit's Nelder-Mead lag search at an optimum? (issue 19, state space)

The state-space methods' Roger fit optimises its lags by Nelder-Mead in log beta on the
variable-projection objective (``gustloads.rfa._optimize_lags``), with lags kept within
``LAG_BOUNDS`` x k_max and neighbours at least ``LAG_MIN_RATIO`` apart (a trial outside is
inf). This script takes the problems of the runner's fits of the built-in GTA and typical
section (the state-space, hybrid and Lyapunov methods; the GTA also as its symmetric
family), runs today's Nelder-Mead, then a projected Gauss-Newton (Levenberg-Marquardt on
the residuals, finite-difference Jacobian, the ratio and bound constraints as an active set)
started from Nelder-Mead's own result, and prints both objectives, how far the lags move and
how many neighbours sit on the ratio wall. A lower objective from Nelder-Mead's own point
means that point is not a (constrained) local minimum: a faster optimiser cannot then "land
on the same optimum", it changes the fit.

Prints only; nothing is asserted. Run: ``python benchmarks/lag_optimum.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gustloads.threads import one_blas_thread  # noqa: E402

one_blas_thread()

import numpy as np  # noqa: E402

import gustloads.rfa as rfa  # noqa: E402

FD_STEP = 1e-7
"""Forward-difference step in log beta of the Jacobian."""
STOP_DECREASE = 1e-10
"""Gauss-Newton stops when a full step lowers the objective by less than this (relative)."""
MAX_ITER = 200
ACTIVE_TOL = 1e-12
"""A constraint within this of its bound is active at the start."""


def _residuals(obj: rfa._RogerObjective):
    """r(beta), the stacked residuals of every column group: obj(beta) = ||r||^2."""
    def r(beta):
        beta = np.asarray(beta, float)
        nk, nl = obj.k2.size, beta.size
        b2 = beta * beta
        D = 1.0 / (b2 + obj.k2c)
        lag = np.concatenate([obj.k2sq[:, None] * D, obj.ksq[:, None] * (beta * D)])
        n2 = obj.tk2 @ D
        if obj.kf.size:
            Df = 1.0 / (b2 + obj.kf2[:, None])
            lagf = np.concatenate([obj.kf2[:, None] * Df, obj.kf[:, None] * (beta * Df)])
            n2f = obj.kf2 @ Df
        out = []
        for g in obj.groups:
            M = np.empty((2 * nk, g["nfix"] + nl))
            M[:, :g["nfix"]] = g["Ms"]
            if g["Cs"] is None:
                M[:, g["nfix"]:] = lag / np.sqrt(n2)
                Z, Ur = g["R"], rfa._range_basis(M)
            else:
                n2c = n2 + g["n_slope"] / b2 + (n2f if obj.kf.size else 0.0)
                rows = ([lagf] if obj.kf.size else []) + [1.0 / beta[None, :]] * g["n_slope"]
                s = 1.0 / np.sqrt(n2c)
                M[:, g["nfix"]:] = lag * s
                K, Ur = rfa._constrained_basis(M, np.concatenate([g["Cs"], np.vstack(rows) * s],
                                                                 axis=1))
                Z = g["Rb"] - g["Rd"] @ K.T
            out.append((Z - (Z @ Ur) @ Ur.T).ravel())
        return np.concatenate(out)
    return r


def projected_gauss_newton(prob, beta0, kmax):
    """Return (lags, objective, evaluations) of a constrained Gauss-Newton from beta0."""
    lo, hi = np.log(rfa.LAG_BOUNDS[0] * kmax), np.log(rfa.LAG_BOUNDS[1] * kmax)
    gap = np.log(rfa.LAG_MIN_RATIO) * (1 + 1e-12)
    rf = _residuals(rfa._RogerObjective(prob))
    th = np.sort(np.clip(np.log(np.asarray(beta0, float)), lo, hi))
    n = th.size
    evals = [0]

    def R(t):
        evals[0] += 1
        return rf(np.exp(t))

    # A th >= b: th[i+1] - th[i] >= gap, th[0] >= lo, -th[-1] >= -hi
    A = np.zeros((n + 1, n))
    for i in range(n - 1):
        A[i, i], A[i, i + 1] = -1.0, 1.0
    A[n - 1, 0], A[n, n - 1] = 1.0, -1.0
    b = np.r_[np.full(n - 1, gap), lo, -hi]
    for i in range(1, n):
        th[i] = max(th[i], th[i - 1] + gap)
    r0 = R(th)
    J = r0 @ r0
    active = set(np.flatnonzero(A @ th - b <= ACTIVE_TOL).tolist())
    mu = 1e-3
    for _ in range(MAX_ITER):
        Jac = np.empty((r0.size, n))
        for j in range(n):
            tp = th.copy()
            tp[j] += FD_STEP
            Jac[:, j] = (R(tp) - r0) / FD_STEP
        g, H = Jac.T @ r0, Jac.T @ Jac
        while True:  # the step on the active constraints' null space; release by multiplier
            act = sorted(active)
            if act:
                _, s, vt = np.linalg.svd(A[act])
                N = vt[int(np.sum(s > 1e-12)):].T
            else:
                N = np.eye(n)
            Hn = N.T @ H @ N
            d = N @ np.linalg.solve(Hn + mu * np.diag(np.diag(Hn) + 1e-30), -(N.T @ g)) \
                if N.shape[1] else np.zeros(n)
            if not act:
                break
            lam = np.linalg.lstsq(A[act].T, H @ d + g, rcond=None)[0]
            if lam.min() >= -1e-12 * max(1.0, np.abs(lam).max()):
                break
            active.discard(act[int(np.argmin(lam))])
        alpha, hit = 1.0, None
        for k in set(range(A.shape[0])) - active:
            ad = A[k] @ d
            if ad < 0 and (b[k] - A[k] @ th) / ad < alpha:
                alpha, hit = max((b[k] - A[k] @ th) / ad, 0.0), k
        tn = th + alpha * d
        rn = R(tn)
        Jn = rn @ rn
        if Jn < J:
            done = (J - Jn) / J < STOP_DECREASE and hit is None
            th, r0, J = tn, rn, Jn
            if hit is not None:
                active.add(hit)
            mu = max(mu / 3, 1e-12)
            if done:
                break
        else:
            mu *= 4
            if mu > 1e10:
                break
    return np.exp(th), J, evals[0]


def main():
    from gustloads.runner import methods
    from gustloads.runner.models import load_model

    seen = []
    real = rfa._optimize_lags

    def capture(prob, beta0, kmax):
        t = time.process_time()
        lags = real(prob, beta0, kmax)
        seen.append((prob, np.asarray(beta0, float), kmax, lags, time.process_time() - t))
        return lags

    rfa._optimize_lags = capture
    for ref in ("builtin:gta", "builtin:typical-section"):
        mach = 0.3 if ref == "builtin:gta" else load_model(ref).aero[0].mach
        for method in ("state-space", "hybrid", "lyapunov"):
            for family in ((None, "symmetric") if ref == "builtin:gta" else (None,)):
                seen.append(f"{ref} {method}" + (f" ({family})" if family else ""))
                methods._rfa_cached(ref, mach, 0.41, method, (), family)
    done = set()
    label = ""
    for item in seen:
        if isinstance(item, str):
            label = item
            continue
        prob, beta0, kmax, nm, nm_cpu = item
        if (beta0.tobytes(), nm.tobytes()) in done:
            continue
        done.add((beta0.tobytes(), nm.tobytes()))
        obj = rfa._RogerObjective(prob)
        J_nm = obj(nm)
        t = time.process_time()
        lags, J, evals = projected_gauss_newton(prob, nm, kmax)
        cpu = time.process_time() - t
        ratios = np.sort(nm)[1:] / np.sort(nm)[:-1]
        wall = int(np.sum(ratios < rfa.LAG_MIN_RATIO * (1 + 1e-4)))
        moved = float(np.exp(np.max(np.abs(np.log(np.sort(lags) / np.sort(nm))))))
        print(f"{label}, {nm.size} lags: Nelder-Mead objective {J_nm:.6e} ({nm_cpu:.3f} s); "
              f"Gauss-Newton from its result {J:.6e} ({J / J_nm - 1:+.1%}; {evals} evaluations, "
              f"{cpu:.3f} s); lags moved by up to a factor {moved:.2f}; "
              f"{wall} of {ratios.size} neighbour ratios on the {rfa.LAG_MIN_RATIO} wall")


if __name__ == "__main__":
    main()
