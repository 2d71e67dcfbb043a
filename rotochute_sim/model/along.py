"""The model's loads along a prescribed motion: the rigid states of every frame are given (the measured
motion), the contact springs are integrated between frames along it (RK4 on the linearly interpolated
states, ``sub`` steps per frame), the actuators are given too.

One compiled loop (numba): in Python it was a loop of a few thousand calls per trial into the
compiled right-hand side, 0.6 s per trial, and discovery asks for it some fifty times per search.
It calls the same ``dynamics`` functions in the same order, so the loads are the same to the bit.
``rotor_lag_along`` drives the tip-path-plane filters (Eqs. 15-16, ``dynamics.rotor_lag_rates``) along the
same motion.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rotochute_sim.model import dynamics as dyn


@njit(cache=True)
def _turn_half_step(f0, f1, psi_dot, h, tau, inertial):
    """The filtered angles (rad) after h s of the inertial lag's turn term alone (midpoint rule)."""
    d0, d1 = dyn.rotor_lag_rates(f0, f1, 0.0, 0.0, psi_dot, tau, inertial)
    d0, d1 = dyn.rotor_lag_rates(f0 + 0.5 * h * d0, f1 + 0.5 * h * d1, 0.0, 0.0, psi_dot, tau, inertial)
    return f0 + h * d0, f1 + h * d1


@njit(cache=True)
def rotor_lag_along(euler, psi_dot, g, dt_f, tau, inertial, out):
    """out[k] = the filtered tip-path-plane roll and pitch (rad) at frame k, Eqs. 15-16 driven by the prescribed
    Euler angles ``euler`` (N,3) rad and yaw rate ``psi_dot`` (N,) rad/s every ``dt_f`` s from the body's own attitude:
    the relaxation toward the body's angles exact over a frame (``g`` = 1 - exp(-dt_f / tau)) on their mean; with
    the inertial lag (weight ``inertial``) its turn term (``dynamics.rotor_lag_rates``) a half frame before and after
    it (Strang splitting: second order in the frame)."""
    n = euler.shape[0]
    out[0, 0], out[0, 1] = euler[0, 0], euler[0, 1]
    for k in range(1, n):
        f0, f1 = out[k - 1, 0], out[k - 1, 1]
        r = 0.5 * (psi_dot[k] + psi_dot[k - 1])
        if inertial != 0.0:
            f0, f1 = _turn_half_step(f0, f1, r, 0.5 * dt_f, tau, inertial)
        f0 = f0 + g * (0.5 * (euler[k, 0] + euler[k - 1, 0]) - f0)
        f1 = f1 + g * (0.5 * (euler[k, 1] + euler[k - 1, 1]) - f1)
        if inertial != 0.0:
            f0, f1 = _turn_half_step(f0, f1, r, 0.5 * dt_f, tau, inertial)
        out[k, 0], out[k, 1] = f0, f1


@njit(cache=True)
def loads_along(X, act, cmd, x0, dt_f, sub, prm, verts, rmax, keep, outs, das, vdepths, vfns, vvels):
    """outs[k] = the model's outputs (loads, contact, mass properties) at the rigid state X[k] (Eqs. 1-35), the
    springs integrated along the motion from x0; with ``keep`` also each frame's da, vertex depth, normal force
    and velocity (the effects' snapshots)."""
    n = X.shape[0]
    nx = x0.shape[0]
    nr = dyn.N_RIGID
    nv = verts.shape[0]
    x = x0.copy()
    a = act[0].copy()
    active = np.zeros(nv, dtype=np.bool_)
    vdepth, vfn, vvel = np.zeros(nv), np.zeros(nv), np.zeros((nv, 3))
    dx, da, out = np.zeros(nx), np.zeros(dyn.N_AUX), np.zeros(dyn.N_OUT)
    ext = np.zeros(6)
    ns = nx - nr
    base = np.zeros(ns)
    ks = np.zeros((4, ns))
    xr = np.zeros(nr)
    hs = dt_f / sub
    stage_at = (0.0, 0.5, 0.5, 1.0)  # RK4's stage points and weights of the previous stage's slope
    for k in range(n):
        x[:nr] = X[k]
        a[:] = act[k]
        rc, pc = cmd[k, 0], cmd[k, 1]
        dyn.mark_active(x, a, dt_f, prm, verts, rmax, active, out)
        dyn.derivatives(x, a, rc, pc, ext, prm, verts, active, dx, da, out, vdepth, vfn, vvel)
        outs[k] = out
        if keep:
            das[k] = da
            vdepths[k] = vdepth
            vfns[k] = vfn
            vvels[k] = vvel
        if k == n - 1:
            break
        n_act = dyn.mark_active(x, a, dt_f, prm, verts, rmax, active, out)
        if n_act == 0:
            x[nr:] = 0.0  # all springs relaxed (they were, or the hull left the ground)
            continue
        for j in range(sub):
            s0, s1 = j / sub, (j + 1) / sub
            for i in range(ns):
                base[i] = x[nr + i]
            for st in range(4):
                s = s0 if st == 0 else (s1 if st == 3 else 0.5 * (s0 + s1))
                for i in range(nr):
                    xr[i] = X[k, i] + s * (X[k + 1, i] - X[k, i])
                x[:nr] = xr
                for i in range(ns):
                    x[nr + i] = base[i] + (stage_at[st] * hs * ks[st - 1, i] if st > 0 else 0.0)
                dyn.derivatives(x, a, rc, pc, ext, prm, verts, active, dx, da, out, vdepth, vfn, vvel)
                for i in range(ns):
                    ks[st, i] = dx[nr + i]
            for i in range(ns):
                x[nr + i] = base[i] + hs / 6.0 * (ks[0, i] + 2.0 * ks[1, i] + 2.0 * ks[2, i] + ks[3, i])
            for i in range(nr):
                x[i] = X[k, i] + s1 * (X[k + 1, i] - X[k, i])
            dyn.reset_released(x, a, prm, verts, active, out)
