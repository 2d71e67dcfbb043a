"""The mismatch world's equations of motion, compiled (numba): an independent build of paper Eqs. 1-40.

Written apart from ``rotochute_sim.model.dynamics`` on purpose (it is the truth the model is
tested against, so it must not share the model's code or mistakes). Same physics as the
paper, different form:

- translation integrated in the inertial frame (m dv_I/dt = F_I), attitude as a quaternion
  (Eq. 1-2 without Euler angles), rotation by Eq. 5 in body axes;
- thrust T = T_ref (Omega/Omega_ref)^n times an exponential ground effect, along a
  tip-path-plane axis that lags the shaft as a unit vector (Eqs. 13-19 in vector form);
- ESC with a slew-rate limit, then a first-order motor lag (up/down);
- contact: per vertex, Hunt-Crossley F = F_ref (d/d_ref)^n (1 + 1.5 alpha dd/dt) plus a
  slow-motion foam damping C (d/d_ref)^m v_s tanh(dd/dt / v_s) that saturates at impact
  speeds, with a regularized Coulomb friction and no spring states (the paper's Goyal
  pairs, Eqs. 20-40, are replaced);
- C_D and CP blended with rotor speed (the model switches them on the command).

Hidden effects (``eff`` vector, zero = off) are written in the world's own terms.

State ``s`` (N_STATE):
  0-2 mass centre, paper inertial (z down), m | 3-5 its velocity, inertial, m/s |
  6-9 quaternion body->inertial (w, x, y, z) | 10-12 p, q, r, rad/s |
  13-15 tip-path-plane thrust axis, inertial unit vector | 16 rotor speed, rad/s |
  17 ESC speed reference, rad/s | 18 lower-rotor phase, rad | 19 charge drawn, C | 20 psi_IM, rad.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

N_STATE = 21
S_POS, S_VEL, S_Q, S_W, S_N = 0, 3, 6, 10, 13
S_OMEGA, S_OMREF, S_PHASE, S_CHARGE, S_PSI = 16, 17, 18, 19, 20

PRM_NAMES = (
    "g",
    "rho",
    "m_b",
    "cgb_x",
    "cgb_y",
    "cgb_z",
    "ib_xx",
    "ib_xy",
    "ib_xz",
    "ib_yy",
    "ib_yz",
    "ib_zz",
    "m_im",
    "p_x",
    "p_y",
    "p_z",
    "d_im",
    "hub_x",
    "hub_y",
    "hub_z",
    "cp_wl_pow",
    "cp_wl_unpow",
    "cd_pow",
    "cd_unpow",
    "blend_speed",
    "clp",
    "cmq",
    "cnr",
    "d_ref_aero",
    "s_ref",
    "t_ref",
    "om_ref",
    "t_exp",
    "ge_gain",
    "ge_len",
    "rotor_r",
    "tpp_tau",
    "slew_up",
    "slew_down",
    "esc_tau",
    "tau_up",
    "tau_down",
    "i_ref",
    "i_exp",
    "v_motor",
    "servo_rate",
    "servo_tau",
    "f_ref",
    "d_ref",
    "c_exp",
    "alpha",
    "c_damp",
    "c_damp_exp",
    "v_damp",
    "mu",
    "v_slip",
    "dt_stab",
    "rmax",
    "area_ratio",
)
PRM = {n: i for i, n in enumerate(PRM_NAMES)}
N_PRM = len(PRM_NAMES)
(
    G,
    RHO,
    M_B,
    CGB_X,
    CGB_Y,
    CGB_Z,
    IB_XX,
    IB_XY,
    IB_XZ,
    IB_YY,
    IB_YZ,
    IB_ZZ,
    M_IM,
    P_X,
    P_Y,
    P_Z,
    D_IM,
    HUB_X,
    HUB_Y,
    HUB_Z,
    CP_WL_POW,
    CP_WL_UNPOW,
    CD_POW,
    CD_UNPOW,
    BLEND,
    CLP,
    CMQ,
    CNR,
    DREF,
    SREF,
    T_REF,
    OM_REF,
    T_EXP,
    GE_GAIN,
    GE_LEN,
    ROTOR_R,
    TPP_TAU,
    SLEW_UP,
    SLEW_DOWN,
    ESC_TAU,
    TAU_UP,
    TAU_DOWN,
    I_REF,
    I_EXP,
    V_MOTOR,
    SERVO_RATE,
    SERVO_TAU,
    F_REF,
    D_REF,
    C_EXP,
    ALPHA,
    C_DAMP,
    C_DAMP_EXP,
    V_DAMP,
    MU,
    V_SLIP,
    DT_STAB,
    RMAX,
    AREA_RATIO,
) = range(N_PRM)

#: hidden effects, in the world's terms (library names and parameter meanings)
EFF_NAMES = ("k_climb", "c_h", "tilt_x", "tilt_y", "c_q", "k3", "wind_x", "wind_y", "r_int")
N_EFF = len(EFF_NAMES)
K_CLIMB, C_H, TILT_X, TILT_Y, C_Q, K3, WIND_X, WIND_Y, R_INT = range(N_EFF)

#: diagnostics written by the right-hand side
OUT_NAMES = ("thrust", "current", "n_contact", "normal_force", "hub_height", "ge", "cg_x", "cg_y", "cg_z", "mass")
N_OUT = len(OUT_NAMES)
O_THRUST, O_CURRENT, O_NC, O_FN, O_HUB_H, O_GE, O_CG, _O_CGY, _O_CGZ, O_MASS = range(N_OUT)

OK, DIVERGED = 0, 1


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def rotation(q, R):
    """Body->inertial rotation matrix of the unit quaternion q (w, x, y, z) into R (3, 3)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True)
def mass_properties(prm, psi_im, cg, inertia):
    """Mass (kg); mass centre from F (m) into cg and [I] about it into inertia (3, 3), internal mass at psi_IM (parallel axis)."""
    mb, mi = prm[M_B], prm[M_IM]
    r0 = prm[P_X] + prm[D_IM] * math.cos(psi_im)
    r1 = prm[P_Y] + prm[D_IM] * math.sin(psi_im)
    r2 = prm[P_Z]
    m = mb + mi
    cg[0] = (mb * prm[CGB_X] + mi * r0) / m
    cg[1] = (mb * prm[CGB_Y] + mi * r1) / m
    cg[2] = (mb * prm[CGB_Z] + mi * r2) / m
    b = (prm[CGB_X] - cg[0], prm[CGB_Y] - cg[1], prm[CGB_Z] - cg[2])
    c = (r0 - cg[0], r1 - cg[1], r2 - cg[2])
    b2 = b[0] * b[0] + b[1] * b[1] + b[2] * b[2]
    c2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
    ib = (
        (prm[IB_XX], prm[IB_XY], prm[IB_XZ]),
        (prm[IB_XY], prm[IB_YY], prm[IB_YZ]),
        (prm[IB_XZ], prm[IB_YZ], prm[IB_ZZ]),
    )
    for i in range(3):
        for j in range(3):
            d = 1.0 if i == j else 0.0
            inertia[i, j] = ib[i][j] + mb * (b2 * d - b[i] * b[j]) + mi * (c2 * d - c[i] * c[j])
    return m


@njit(cache=True)
def solve3(A, b0, b1, b2):
    """A^-1 b for a 3x3 matrix (Cramer's rule; numba's np.linalg would allocate on every call)."""
    det = (
        A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
        - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
        + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])
    )
    x0 = (
        b0 * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
        - A[0, 1] * (b1 * A[2, 2] - A[1, 2] * b2)
        + A[0, 2] * (b1 * A[2, 1] - A[1, 1] * b2)
    ) / det
    x1 = (
        A[0, 0] * (b1 * A[2, 2] - A[1, 2] * b2)
        - b0 * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
        + A[0, 2] * (A[1, 0] * b2 - b1 * A[2, 0])
    ) / det
    x2 = (
        A[0, 0] * (A[1, 1] * b2 - b1 * A[2, 1])
        - A[0, 1] * (A[1, 0] * b2 - b1 * A[2, 0])
        + b0 * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])
    ) / det
    return x0, x1, x2


@njit(cache=True)
def shaft_axis_B(eff):
    """Unit thrust direction of the rotor shaft in body axes: -K_B tilted by tilt_x about I_B, then tilt_y about J_B."""
    tx, ty = eff[TILT_X], eff[TILT_Y]
    return -math.sin(ty) * math.cos(tx), math.sin(tx), -math.cos(tx) * math.cos(ty)


@njit(cache=True)
def thrust_oge(prm, omega):
    """Thrust out of ground effect (N): T_ref (Omega / Omega_ref)^n."""
    if omega <= 0.0:
        return 0.0
    return prm[T_REF] * (omega / prm[OM_REF]) ** prm[T_EXP]


@njit(cache=True)
def ground_effect(prm, hub_height):
    """T_IGE / T_OGE = 1 + gain exp(-h / (L R)), h the hub height above the ground (m)."""
    h = max(hub_height, 0.0)
    return 1.0 + prm[GE_GAIN] * math.exp(-h / (prm[GE_LEN] * prm[ROTOR_R]))


@njit(cache=True)
def motor_current(prm, omega, powered):
    """Battery current (A): I_ref (Omega / Omega_ref)^m while powered."""
    if not powered or omega <= 0.0:
        return 0.0
    return prm[I_REF] * (omega / prm[OM_REF]) ** prm[I_EXP]


@njit(cache=True)
def contact_loads(s, R, cg, prm, eff, verts, dt_stab, inv_m_eff, fn_buf, vt_buf, out):
    """Nonlinear spring-damper normal force and regularized Coulomb friction at every vertex below the ground.

    Returns the summed force (inertial, N) and the moment about the mass centre (inertial, N m).
    """
    fx = fy = fz = 0.0
    mx = my = mz = 0.0
    n_c = 0
    fn_sum = 0.0
    if s[S_POS + 2] + prm[RMAX] < 0.0:  # the whole hull is above the ground
        out[O_NC] = 0.0
        out[O_FN] = 0.0
        return fx, fy, fz, mx, my, mz
    p, q, r = s[S_W], s[S_W + 1], s[S_W + 2]
    fref, dref, cexp, alpha = prm[F_REF], prm[D_REF], prm[C_EXP], prm[ALPHA]
    cdamp, cdexp, vdamp = prm[C_DAMP], prm[C_DAMP_EXP], prm[V_DAMP]
    k3 = eff[K3] * prm[AREA_RATIO]
    nv = verts.shape[0]
    # pass 1: normal forces (Hunt & Crossley 1975 family) and the contact points' velocities
    for i in range(nv):
        rb0, rb1, rb2 = verts[i, 0] - cg[0], verts[i, 1] - cg[1], verts[i, 2] - cg[2]
        d = s[S_POS + 2] + R[2, 0] * rb0 + R[2, 1] * rb1 + R[2, 2] * rb2  # penetration, z down
        fn_buf[i] = 0.0
        if d <= 0.0:
            continue
        wb0, wb1, wb2 = _cross(p, q, r, rb0, rb1, rb2)
        vx = s[S_VEL] + R[0, 0] * wb0 + R[0, 1] * wb1 + R[0, 2] * wb2
        vy = s[S_VEL + 1] + R[1, 0] * wb0 + R[1, 1] * wb1 + R[1, 2] * wb2
        vz = s[S_VEL + 2] + R[2, 0] * wb0 + R[2, 1] * wb1 + R[2, 2] * wb2
        dd = d / dref
        fn = fref * dd**cexp * (1.0 + 1.5 * alpha * vz)  # vz > 0: moving into the ground
        fn += cdamp * dd**cdexp * vdamp * math.tanh(vz / vdamp) + k3 * d * d * d
        if fn < 0.0:
            fn = 0.0  # the ground pushes, never pulls
        fn_buf[i] = fn
        vt_buf[i, 0] = vx
        vt_buf[i, 1] = vy
        fn_sum += fn
        n_c += 1
    if n_c == 0:
        out[O_NC] = 0.0
        out[O_FN] = 0.0
        return fx, fy, fz, mx, my, mz
    # the friction's slope mu F_N / v_s, acting on the contact's effective mass, must stay
    # inside the explicit RK4 stability region: v_s >= mu F_N dt inv_m_eff / 2
    mu = prm[MU]
    vs = max(prm[V_SLIP], 0.5 * mu * fn_sum * dt_stab * inv_m_eff)
    vs2 = vs * vs
    # pass 2: forces and moments
    for i in range(nv):
        fn = fn_buf[i]
        if fn <= 0.0:
            continue
        vx, vy = vt_buf[i, 0], vt_buf[i, 1]
        scale = -mu * fn / math.sqrt(vx * vx + vy * vy + vs2)
        f0, f1, f2 = scale * vx, scale * vy, -fn
        rb0, rb1, rb2 = verts[i, 0] - cg[0], verts[i, 1] - cg[1], verts[i, 2] - cg[2]
        ri0 = R[0, 0] * rb0 + R[0, 1] * rb1 + R[0, 2] * rb2
        ri1 = R[1, 0] * rb0 + R[1, 1] * rb1 + R[1, 2] * rb2
        ri2 = R[2, 0] * rb0 + R[2, 1] * rb1 + R[2, 2] * rb2
        c0, c1, c2 = _cross(ri0, ri1, ri2, f0, f1, f2)
        fx += f0
        fy += f1
        fz += f2
        mx += c0
        my += c1
        mz += c2
    out[O_NC] = n_c
    out[O_FN] = fn_sum
    return fx, fy, fz, mx, my, mz


@njit(cache=True)
def derivatives(s, rotor_cmd, psi_cmd, prm, eff, verts, ws, fn_buf, vt_buf, ds, out):
    """ds = d s / dt at state s under the commands (rad/s, rad); loads and diagnostics into out. ws: (2, 3, 3) work space."""
    R, inertia = ws[0], ws[1]
    q = s[S_Q : S_Q + 4]
    rotation(q, R)
    cg = out[O_CG : O_CG + 3]
    m = mass_properties(prm, s[S_PSI], cg, inertia)
    p, qq, r = s[S_W], s[S_W + 1], s[S_W + 2]
    omega = s[S_OMEGA]
    powered = rotor_cmd > 0.0
    # velocity of the mass centre relative to the air, body axes (steady room wind, inertial)
    ax = s[S_VEL] - eff[WIND_X]
    ay = s[S_VEL + 1] - eff[WIND_Y]
    az = s[S_VEL + 2]
    u = R[0, 0] * ax + R[1, 0] * ay + R[2, 0] * az
    v = R[0, 1] * ax + R[1, 1] * ay + R[2, 1] * az
    w = R[0, 2] * ax + R[1, 2] * ay + R[2, 2] * az

    # weight (Eq. 8), inertial
    FxI, FyI, FzI = 0.0, 0.0, m * prm[G]
    # body aerodynamics (Eqs. 9-12), coefficients blended with rotor speed, body axes
    bl = min(max(omega / prm[BLEND], 0.0), 1.0)
    cd = prm[CD_UNPOW] + bl * (prm[CD_POW] - prm[CD_UNPOW])
    cpwl = prm[CP_WL_UNPOW] + bl * (prm[CP_WL_POW] - prm[CP_WL_UNPOW])
    rc0, rc1, rc2 = -cg[0], -cg[1], cpwl - cg[2]  # CP on the axis (Table 1: SL = BL = 0)
    o0, o1, o2 = _cross(p, qq, r, rc0, rc1, rc2)
    uc, vc, wc = u + o0, v + o1, w + o2
    vcp = math.sqrt(uc * uc + vc * vc + wc * wc)
    k = -0.5 * prm[RHO] * vcp * prm[SREF] * cd
    XB, YB, ZB = k * uc, k * vc, k * wc
    m0, m1, m2 = _cross(rc0, rc1, rc2, XB, YB, ZB)
    kd = 0.25 * prm[RHO] * vcp * prm[SREF] * prm[DREF] * prm[DREF]
    LB, MB, NB = kd * prm[CLP] * p + m0, kd * prm[CMQ] * qq + m1, kd * prm[CNR] * r + m2

    # rotor (Eqs. 13-19 in vector form): thrust along the lagged tip-path-plane axis at the hub
    rr0, rr1, rr2 = prm[HUB_X] - cg[0], prm[HUB_Y] - cg[1], prm[HUB_Z] - cg[2]
    hub_h = -(s[S_POS + 2] + R[2, 0] * rr0 + R[2, 1] * rr1 + R[2, 2] * rr2)
    nI0, nI1, nI2 = s[S_N], s[S_N + 1], s[S_N + 2]
    nn = math.sqrt(nI0 * nI0 + nI1 * nI1 + nI2 * nI2)
    nI0, nI1, nI2 = nI0 / nn, nI1 / nn, nI2 / nn
    n0 = R[0, 0] * nI0 + R[1, 0] * nI1 + R[2, 0] * nI2
    n1 = R[0, 1] * nI0 + R[1, 1] * nI1 + R[2, 1] * nI2
    n2 = R[0, 2] * nI0 + R[1, 2] * nI1 + R[2, 2] * nI2
    h0, h1, h2 = _cross(p, qq, r, rr0, rr1, rr2)
    vh0, vh1, vh2 = u + h0, v + h1, w + h2  # hub airspeed, body
    vclimb = vh0 * n0 + vh1 * n1 + vh2 * n2  # along the thrust: climbing > 0
    ge = ground_effect(prm, hub_h)
    thrust = thrust_oge(prm, omega) * ge
    if eff[K_CLIMB] != 0.0:  # climb inflow: thrust lost climbing through the rotor's own wake
        thrust *= math.exp(-eff[K_CLIMB] * vclimb)
    XR, YR, ZR = thrust * n0, thrust * n1, thrust * n2
    if eff[C_H] != 0.0:  # rotor in-plane drag (H-force), ~ Omega v_inplane
        ch = -eff[C_H] * abs(omega)
        XR += ch * (vh0 - vclimb * n0)
        YR += ch * (vh1 - vclimb * n1)
        ZR += ch * (vh2 - vclimb * n2)
    LR, MR, NR = _cross(rr0, rr1, rr2, XR, YR, ZR)
    if eff[C_Q] != 0.0:  # net yaw torque of the coaxial pair about the shaft (-n: along K_B)
        cq = eff[C_Q] * omega * omega
        LR -= cq * n0
        MR -= cq * n1
        NR -= cq * n2
    # tip-path plane lags the (possibly tilted) shaft: dn/dt = (s - (s.n) n) / tau
    sb0, sb1, sb2 = shaft_axis_B(eff)
    sI0 = R[0, 0] * sb0 + R[0, 1] * sb1 + R[0, 2] * sb2
    sI1 = R[1, 0] * sb0 + R[1, 1] * sb1 + R[1, 2] * sb2
    sI2 = R[2, 0] * sb0 + R[2, 1] * sb1 + R[2, 2] * sb2
    sn = sI0 * nI0 + sI1 * nI1 + sI2 * nI2
    ds[S_N] = (sI0 - sn * nI0) / prm[TPP_TAU]
    ds[S_N + 1] = (sI1 - sn * nI1) / prm[TPP_TAU]
    ds[S_N + 2] = (sI2 - sn * nI2) / prm[TPP_TAU]

    # contact
    i_min = min(inertia[0, 0], inertia[1, 1])
    inv_m_eff = 1.0 / m + prm[RMAX] * prm[RMAX] / i_min
    fcx, fcy, fcz, mcx, mcy, mcz = contact_loads(
        s, R, cg, prm, eff, verts, prm[DT_STAB], inv_m_eff, fn_buf, vt_buf, out
    )

    # sums: inertial force, body moment
    XBR, YBR, ZBR = XB + XR, YB + YR, ZB + ZR
    FxI += R[0, 0] * XBR + R[0, 1] * YBR + R[0, 2] * ZBR + fcx
    FyI += R[1, 0] * XBR + R[1, 1] * YBR + R[1, 2] * ZBR + fcy
    FzI += R[2, 0] * XBR + R[2, 1] * YBR + R[2, 2] * ZBR + fcz
    L = LB + LR + R[0, 0] * mcx + R[1, 0] * mcy + R[2, 0] * mcz
    M = MB + MR + R[0, 1] * mcx + R[1, 1] * mcy + R[2, 1] * mcz
    N = NB + NR + R[0, 2] * mcx + R[1, 2] * mcy + R[2, 2] * mcz

    # kinematics and dynamics: Eq. 1 (inertial), quaternion rate, Eq. 4 (inertial form), Eq. 5
    for j in range(3):
        ds[S_POS + j] = s[S_VEL + j]
    ds[S_VEL] = FxI / m
    ds[S_VEL + 1] = FyI / m
    ds[S_VEL + 2] = FzI / m
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    ds[S_Q] = -0.5 * (qx * p + qy * qq + qz * r)
    ds[S_Q + 1] = 0.5 * (qw * p + qy * r - qz * qq)
    ds[S_Q + 2] = 0.5 * (qw * qq + qz * p - qx * r)
    ds[S_Q + 3] = 0.5 * (qw * r + qx * qq - qy * p)
    hx = inertia[0, 0] * p + inertia[0, 1] * qq + inertia[0, 2] * r
    hy = inertia[1, 0] * p + inertia[1, 1] * qq + inertia[1, 2] * r
    hz = inertia[2, 0] * p + inertia[2, 1] * qq + inertia[2, 2] * r
    g0, g1, g2 = _cross(p, qq, r, hx, hy, hz)
    ds[S_W], ds[S_W + 1], ds[S_W + 2] = solve3(inertia, L - g0, M - g1, N - g2)

    # ESC reference: toward the command, slew-rate limited
    cmd = rotor_cmd if powered else 0.0
    dref = (cmd - s[S_OMREF]) / prm[ESC_TAU]
    ds[S_OMREF] = min(max(dref, -prm[SLEW_DOWN]), prm[SLEW_UP])
    # motor: first-order lag toward the reference, lowered by the battery's sag under load
    current = motor_current(prm, omega, powered)
    target = s[S_OMREF] * max(1.0 - eff[R_INT] * current / prm[V_MOTOR], 0.0) if powered else 0.0
    tau = prm[TAU_UP] if target > omega else prm[TAU_DOWN]
    ds[S_OMEGA] = (target - omega) / tau
    ds[S_PHASE] = omega
    ds[S_CHARGE] = current
    rate = (psi_cmd - s[S_PSI]) / prm[SERVO_TAU]
    ds[S_PSI] = min(max(rate, -prm[SERVO_RATE]), prm[SERVO_RATE])

    out[O_THRUST] = thrust
    out[O_CURRENT] = current
    out[O_HUB_H] = hub_h
    out[O_GE] = ge
    out[O_MASS] = m


@njit(cache=True)
def _normalize(s):
    qn = math.sqrt(s[S_Q] ** 2 + s[S_Q + 1] ** 2 + s[S_Q + 2] ** 2 + s[S_Q + 3] ** 2)
    for j in range(4):
        s[S_Q + j] /= qn
    nn = math.sqrt(s[S_N] ** 2 + s[S_N + 1] ** 2 + s[S_N + 2] ** 2)
    for j in range(3):
        s[S_N + j] /= nn


@njit(cache=True)
def rk4_step(s, dt, rotor_cmd, psi_cmd, prm, eff, verts, ws, fn_buf, vt_buf, k, st, out):
    """One classical RK4 step of s in place; k (4, N_STATE), st (N_STATE,) work space."""
    n = s.shape[0]
    derivatives(s, rotor_cmd, psi_cmd, prm, eff, verts, ws, fn_buf, vt_buf, k[0], out)
    for stage, h in ((1, 0.5 * dt), (2, 0.5 * dt), (3, dt)):
        for j in range(n):
            st[j] = s[j] + h * k[stage - 1, j]
        derivatives(st, rotor_cmd, psi_cmd, prm, eff, verts, ws, fn_buf, vt_buf, k[stage], out)
    c = dt / 6.0
    for j in range(n):
        s[j] += c * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
    _normalize(s)


@njit(cache=True)
def integrate(s, n_steps, dt, rotor_cmd, psi_cmd, prm, eff, verts, rec_every, rec, rec_out, rec_k, step0, max_speed):
    """n_steps RK4 steps at constant commands, recording s and the diagnostics from row rec_k whenever the global step (step0 + i + 1) is a multiple of rec_every.

    Returns (steps done, status, next record row).
    """
    n = s.shape[0]
    ws = np.zeros((2, 3, 3))
    fn_buf = np.zeros(verts.shape[0])
    vt_buf = np.zeros((verts.shape[0], 2))
    k = np.zeros((4, n))
    st = np.zeros(n)
    out = np.zeros(N_OUT)
    ds = np.zeros(n)
    for i in range(n_steps):
        rk4_step(s, dt, rotor_cmd, psi_cmd, prm, eff, verts, ws, fn_buf, vt_buf, k, st, out)
        bad = False
        for j in range(n):
            if not math.isfinite(s[j]):
                bad = True
        if bad or s[S_VEL] ** 2 + s[S_VEL + 1] ** 2 + s[S_VEL + 2] ** 2 > max_speed * max_speed:
            return i + 1, DIVERGED, rec_k
        if rec_every > 0 and (step0 + i + 1) % rec_every == 0 and rec_k < rec.shape[0]:
            derivatives(s, rotor_cmd, psi_cmd, prm, eff, verts, ws, fn_buf, vt_buf, ds, out)
            for j in range(n):
                rec[rec_k, j] = s[j]
            for j in range(N_OUT):
                rec_out[rec_k, j] = out[j]
            rec_k += 1
    return n_steps, OK, rec_k


@njit(cache=True)
def evaluate(s, rotor_cmd, psi_cmd, prm, eff, verts, ds, out):
    """Derivative and diagnostics at one state (for tests and the stepping interface)."""
    ws = np.zeros((2, 3, 3))
    fn_buf = np.zeros(verts.shape[0])
    vt_buf = np.zeros((verts.shape[0], 2))
    derivatives(s, rotor_cmd, psi_cmd, prm, eff, verts, ws, fn_buf, vt_buf, ds, out)
