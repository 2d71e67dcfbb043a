"""The model's loads along a prescribed motion: the rigid states of every frame are given (the measured
motion), the contact springs are integrated between frames along it (RK4 on the linearly interpolated
states, ``sub`` steps per frame), the actuators are given too.

One compiled loop (numba): in Python it was a loop of a few thousand calls per trial into the
compiled right-hand side, 0.6 s per trial, and discovery asks for it some fifty times per search.
It calls the same ``dynamics`` functions in the same order, so the loads are the same to the bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rotochute_sim.model import dynamics as dyn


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
