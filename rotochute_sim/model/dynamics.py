"""Equations of motion of the hopping rotochute (paper section II), compiled with numba.

Paper frames throughout: inertial I with z down, body B (I_B forward, J_B right, K_B down),
positions of the structure from F in body axes. One function per load, named for it, with
the equation number. Small vectors travel as tuples of floats so the hot path allocates
nothing; the vertex loop of the contact model is compiled.

State ``x`` (the paper's 2690 with 223 vertices):
  0-2 x, y, z | 3-5 phi, theta, psi | 6-8 u, v, w | 9-11 p, q, r | 12-13 phi_F, theta_F |
  14 + 12 i + (0-2 s1n, 3-5 s2n, 6-8 s1t, 9-11 s2t) for vertex i (inertial frame).
Actuator state ``a`` (rides beside the paper's ODE, same integrator):
  0 rotor speed Omega (rad/s) | 1 lower-rotor phase (rad) | 2 battery charge drawn (C) | 3 psi_IM (rad).
Parameters: ``prm`` (PRM_NAMES, packed by vehicle.pack_params) and the effect block ``eff``
(EFF_NAMES: the library effects' on/off flags and values, packed by vehicle.pack_effects).

Integration (run_schedule): RK4 at the fixed dt, and in flight Dormand-Prince 5(4) steps of
whole multiples of dt under an error estimate while no hull vertex can reach the ground.

Everything compiled lives in this one module on purpose: numba's on-disk cache does not see
a change in a compiled function imported from another file, and would run stale code.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

N_RIGID = 14
N_SPRING = 12
N_AUX = 4
A_OMEGA, A_PHASE, A_CHARGE, A_PSI = 0, 1, 2, 3

# ---- packed parameter vector: index names -------------------------------------------------
PRM_NAMES = (
    "g",
    "rho",
    "m_b",
    "cgb_x",
    "cgb_y",
    "cgb_z",
    "Ib_xx",
    "Ib_xy",
    "Ib_xz",
    "Ib_yy",
    "Ib_yz",
    "Ib_zz",
    "m_im",
    "P_x",
    "P_y",
    "P_z",
    "d_im",
    "R_x",
    "R_y",
    "R_z",
    "cp_x",
    "cp_y",
    "cp_wl_pow",
    "cp_wl_unpow",
    "cd_pow",
    "cd_unpow",
    "clp",
    "cmq",
    "cnr",
    "D",
    "S",
    "tau",
    "k1n",
    "k1t",
    "k2n",
    "k2t",
    "c1n",
    "c1t",
    "c2n",
    "c2t",
    "mu",
    "T_lin",
    "T_quad",
    "rotor_R",
    "ge_strength",
    "ge_min_ratio",
    "tau_up",
    "tau_down",
    "inv_accel",
    "I_0",
    "I_lin",
    "I_quad",
    "V_batt",
    "servo_rate",
    "servo_tau",
    "servo_travel",
    "rmax",
    "lag_inertial",
)
PRM = {n: i for i, n in enumerate(PRM_NAMES)}
#: constants read only through the rotor speed or its thrust (the hub, the powered drag and CP, the thrust and
#: ground-effect laws, the motor, its current and supply): with the rotor stopped and commanded to stay stopped
#: (the rest pose on the cushion, run.settled_state) nothing depends on them
ROTOR_ONLY_PRM = (
    "R_x",
    "R_y",
    "R_z",
    "cp_wl_pow",
    "cd_pow",
    "T_lin",
    "T_quad",
    "rotor_R",
    "ge_strength",
    "ge_min_ratio",
    "tau_up",
    "tau_down",
    "inv_accel",
    "I_0",
    "I_lin",
    "I_quad",
    "V_batt",
)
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
    R_X,
    R_Y,
    R_Z,
    CP_X,
    CP_Y,
    CP_WL_POW,
    CP_WL_UNPOW,
    CD_POW,
    CD_UNPOW,
    CLP,
    CMQ,
    CNR,
    DREF,
    SREF,
    TAU,
    K1N,
    K1T,
    K2N,
    K2T,
    C1N,
    C1T,
    C2N,
    C2T,
    MU,
    T_LIN,
    T_QUAD,
    ROTOR_R,
    GE_STRENGTH,
    GE_MIN_RATIO,
    TAU_UP,
    TAU_DOWN,
    INV_ACCEL,
    I_0,
    I_LIN,
    I_QUAD,
    V_BATT,
    SERVO_RATE,
    SERVO_TAU,
    SERVO_TRAVEL,
    RMAX,
    LAG_INERTIAL,
) = range(N_PRM)

# ---- diagnostics written by the derivative ---------------------------------------------------
OUT_NAMES = (
    "thrust",
    "power",
    "current",
    "n_contact",
    "rotor_height",
    "cg_x",
    "cg_y",
    "cg_z",
    "mass",
    "I_xx",
    "I_xy",
    "I_xz",
    "I_yy",
    "I_yz",
    "I_zz",
    "tdir_x",
    "tdir_y",
    "tdir_z",
    "rR_x",
    "rR_y",
    "rR_z",
    "rCP_x",
    "rCP_y",
    "rCP_z",
    "body_cd",
    "FC_x",
    "FC_y",
    "FC_z",
    "MC_x",
    "MC_y",
    "MC_z",
    "F_x",
    "F_y",
    "F_z",
    "M_x",
    "M_y",
    "M_z",
    "min_depth",
    "powered",
    "ge_factor",
    "psi_mp",
    "mp_key",
    "eff_F_x",
    "eff_F_y",
    "eff_F_z",
    "eff_M_x",
    "eff_M_y",
    "eff_M_z",
)
OUT = {n: i for i, n in enumerate(OUT_NAMES)}
N_OUT = len(OUT_NAMES)
(
    O_THRUST,
    O_POWER,
    O_CURRENT,
    O_NC,
    O_HEIGHT,
    OUT_CG,
    _cgy,
    _cgz,
    OUT_MASS,
    OUT_I,
    _ixy,
    _ixz,
    _iyy,
    _iyz,
    _izz,
    O_TDIR,
    _tdy,
    _tdz,
    O_RR,
    _rry,
    _rrz,
    O_RCP,
    _rcy,
    _rcz,
    O_CD,
    O_FC,
    _fcy,
    _fcz,
    O_MC,
    _mcy,
    _mcz,
    O_F,
    _fy,
    _fz,
    O_M,
    _my,
    _mz,
    O_MIN_DEPTH,
    O_POWERED,
    O_GE,
    O_PSI_MP,
    O_MP_KEY,
    O_EF,
    _efy,
    _efz,
    O_EM,
    _emy,
    _emz,
) = range(N_OUT)

# ---- the library's extra effects, compiled: an on/off flag and the parameters of each ------
#: effect name -> its parameters, in the order they are packed after the flag (effects/library.py)
EFFECT_PARAMS = {
    "climb_inflow": ("k",),
    "rotor_drag": ("c_h",),
    "thrust_misalignment": ("tilt_x", "tilt_y"),
    "yaw_torque": ("c_q",),
    "hardening_cushion": ("k3",),
    "room_draft": ("wind_x", "wind_y"),
    "battery_sag": ("r_int",),
}
EFF_NAMES = tuple(n for e, ps in EFFECT_PARAMS.items() for n in (e, *(f"{e}.{p}" for p in ps)))
EFF = {n: i for i, n in enumerate(EFF_NAMES)}
N_EFF = len(EFF_NAMES)
(
    E_CLIMB,
    E_CLIMB_K,
    E_DRAG,
    E_DRAG_CH,
    E_TILT,
    E_TILT_X,
    E_TILT_Y,
    E_YAW,
    E_YAW_CQ,
    E_HARD,
    E_HARD_K3,
    E_DRAFT,
    E_DRAFT_X,
    E_DRAFT_Y,
    E_SAG,
    E_SAG_R,
) = range(N_EFF)
#: the effect block of a model without library effects
NO_EFFECTS = np.zeros(N_EFF)


@njit(cache=True, inline="always")
def cross(a0, a1, a2, b0, b1, b2):
    """a x b."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def T_IB_elements(phi, theta, psi):
    """Eq. 3 (misprints corrected, docs/CONVENTIONS.md): body -> inertial, row major."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (
        ct * cp,
        sf * st * cp - cf * sp,
        cf * st * cp + sf * sp,
        ct * sp,
        sf * st * sp + cf * cp,
        cf * st * sp - sf * cp,
        -st,
        sf * ct,
        cf * ct,
    )


@njit(cache=True, inline="always")
def wrap_angle(a):
    """a wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, inline="always")
def quat_from_euler(phi, theta, psi):
    """Unit quaternion (w, x, y, z) of the 3-2-1 rotation T_IB (Eq. 3)."""
    cf, sf = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
    )


@njit(cache=True, inline="always")
def euler_from_quat(qw, qx, qy, qz):
    """Euler angles of a quaternion (normalised here), as Eqs. 46-48 take them from T_IB: theta in [-90, 90] deg."""
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
    sth = 2.0 * (qw * qy - qz * qx)
    sth = min(max(sth, -1.0), 1.0)
    phi = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    psi = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return phi, math.asin(sth), psi


@njit(cache=True, inline="always")
def quat_rate(qw, qx, qy, qz, p, q, r):
    """dq/dt = q (x) (0, p, q, r) / 2: attitude kinematics without the Euler singularity (equivalent to Eq. 2)."""
    return (
        -0.5 * (qx * p + qy * q + qz * r),
        0.5 * (qw * p + qy * r - qz * q),
        0.5 * (qw * q + qz * p - qx * r),
        0.5 * (qw * r + qx * q - qy * p),
    )


@njit(cache=True)
def mass_properties(prm, psi_im, out):
    """Mass, mass center from F and [I] about it with the internal mass at psi_IM (parallel axis)."""
    key = 0.0  # the mass parameters, so a changed parameter vector never reuses the cache
    for j in range(M_B, D_IM + 1):
        key += prm[j] * (j + 1)
    if out[O_PSI_MP] == psi_im and out[O_MP_KEY] == key and out[OUT_MASS] > 0.0:  # already composed
        return
    out[O_PSI_MP] = psi_im
    out[O_MP_KEY] = key
    mb, mi = prm[M_B], prm[M_IM]
    rx = prm[P_X] + prm[D_IM] * math.cos(psi_im)
    ry = prm[P_Y] + prm[D_IM] * math.sin(psi_im)
    rz = prm[P_Z]
    m = mb + mi
    cx = (mb * prm[CGB_X] + mi * rx) / m
    cy = (mb * prm[CGB_Y] + mi * ry) / m
    cz = (mb * prm[CGB_Z] + mi * rz) / m
    bx, by, bz = prm[CGB_X] - cx, prm[CGB_Y] - cy, prm[CGB_Z] - cz
    ix, iy, iz = rx - cx, ry - cy, rz - cz
    b2, i2 = bx * bx + by * by + bz * bz, ix * ix + iy * iy + iz * iz
    out[OUT_MASS] = m
    out[OUT_CG] = cx
    out[OUT_CG + 1] = cy
    out[OUT_CG + 2] = cz
    out[OUT_I] = prm[IB_XX] + mb * (b2 - bx * bx) + mi * (i2 - ix * ix)
    out[OUT_I + 1] = prm[IB_XY] - mb * bx * by - mi * ix * iy
    out[OUT_I + 2] = prm[IB_XZ] - mb * bx * bz - mi * ix * iz
    out[OUT_I + 3] = prm[IB_YY] + mb * (b2 - by * by) + mi * (i2 - iy * iy)
    out[OUT_I + 4] = prm[IB_YZ] - mb * by * bz - mi * iy * iz
    out[OUT_I + 5] = prm[IB_ZZ] + mb * (b2 - bz * bz) + mi * (i2 - iz * iz)


@njit(cache=True, inline="always")
def inertia_solve(out, bx, by, bz):
    """[I]^-1 b for the symmetric inertia matrix held in out (explicit 3x3 inverse by cofactors)."""
    ixx, ixy, ixz = out[OUT_I], out[OUT_I + 1], out[OUT_I + 2]
    iyy, iyz, izz = out[OUT_I + 3], out[OUT_I + 4], out[OUT_I + 5]
    c00 = iyy * izz - iyz * iyz
    c01 = ixz * iyz - ixy * izz
    c02 = ixy * iyz - ixz * iyy
    c11 = ixx * izz - ixz * ixz
    c12 = ixy * ixz - ixx * iyz
    c22 = ixx * iyy - ixy * ixy
    det = ixx * c00 + ixy * c01 + ixz * c02
    return (
        (c00 * bx + c01 * by + c02 * bz) / det,
        (c01 * bx + c11 * by + c12 * bz) / det,
        (c02 * bx + c12 * by + c22 * bz) / det,
    )


@njit(cache=True, inline="always")
def weight_load(m, g, T):
    """Eq. 8: weight in body axes, N: m g (-s_theta, s_phi c_theta, c_phi c_theta), the third row of T_IB."""
    return m * g * T[6], m * g * T[7], m * g * T[8]


@njit(cache=True, inline="always")
def body_aero_load(rho, S, D, cd, clp, cmq, cnr, u, v, w, p, q, r, rcx, rcy, rcz):
    """Eqs. 9-12: body drag at the CP (r_CG->CP = rc) and damping moments; force N, moment N m (body)."""
    ox, oy, oz = cross(p, q, r, rcx, rcy, rcz)
    ucp, vcp, wcp = u + ox, v + oy, w + oz
    vcp_mag = math.sqrt(ucp * ucp + vcp * vcp + wcp * wcp)  # Eq. 10
    k = -0.5 * rho * vcp_mag * S * cd  # Eq. 9
    fx, fy, fz = k * ucp, k * vcp, k * wcp
    kd = 0.25 * rho * vcp_mag * S * D * D  # Eq. 11, damping part
    mx, my, mz = cross(rcx, rcy, rcz, fx, fy, fz)  # Eq. 11-12, [R_CG->CP] {X Y Z}
    return fx, fy, fz, kd * clp * p + mx, kd * cmq * q + my, kd * cnr * r + mz


@njit(cache=True, inline="always")
def rotor_thrust(prm, omega, height):
    """Thrust T (N) from rotor speed (rad/s) and hub height above ground (m), with the ground-effect factor."""
    om = abs(omega)
    t_oge = prm[T_LIN] * om + prm[T_QUAD] * om * om
    if t_oge < 0.0:
        t_oge = 0.0
    R = prm[ROTOR_R]
    h = max(height, prm[GE_MIN_RATIO] * R)
    ratio = R / (4.0 * h)
    ge = 1.0 / (1.0 - prm[GE_STRENGTH] * ratio * ratio)  # Cheeseman & Bennett
    if ge < 1.0:
        ge = 1.0
    return t_oge * ge, ge


@njit(cache=True, inline="always")
def rotor_load(thrust, phi_r, theta_r, rrx, rry, rrz):
    """Eqs. 13-14 and 19: thrust along -K_R through T_BR, and its moment about the mass center."""
    # third column of T_BR (row 2, column 2 misprint corrected; only column 3 enters Eq. 13)
    dx = math.cos(phi_r) * math.sin(theta_r)
    dy = -math.sin(phi_r)
    dz = math.cos(phi_r) * math.cos(theta_r)
    fx, fy, fz = -thrust * dx, -thrust * dy, -thrust * dz
    mx, my, mz = cross(rrx, rry, rrz, fx, fy, fz)
    return fx, fy, fz, mx, my, mz, -dx, -dy, -dz


# ---- extra effects of the library (effects/library.py holds the readable reference loads) ---
# Each returns a force and a moment about the mass center, body axes (N, N m); n is the
# thrust direction n_T, vh the hub velocity v_B + omega x r_CG->R, rr = r_CG->R.


@njit(cache=True, inline="always")
def climb_inflow_load(k, thrust, nx, ny, nz, vhx, vhy, vhz, rrx, rry, rrz):
    """dT = -k V_c T along n_T at the hub, V_c = v_hub . n_T (Leishman 2006, secs. 2.6, 3.3)."""
    vc = vhx * nx + vhy * ny + vhz * nz
    c = -k * vc * thrust
    fx, fy, fz = c * nx, c * ny, c * nz
    mx, my, mz = cross(rrx, rry, rrz, fx, fy, fz)
    return fx, fy, fz, mx, my, mz


@njit(cache=True, inline="always")
def rotor_drag_load(c_h, omega, nx, ny, nz, vhx, vhy, vhz, rrx, rry, rrz):
    """H-force F_H = -c_h |Omega| (v_hub - (v_hub . n_T) n_T) at the hub (Leishman 2006 sec. 3.4)."""
    vn = vhx * nx + vhy * ny + vhz * nz
    c = -c_h * abs(omega)
    fx, fy, fz = c * (vhx - vn * nx), c * (vhy - vn * ny), c * (vhz - vn * nz)
    mx, my, mz = cross(rrx, rry, rrz, fx, fy, fz)
    return fx, fy, fz, mx, my, mz


@njit(cache=True, inline="always")
def thrust_misalignment_load(tilt_x, tilt_y, thrust, nx, ny, nz, rrx, rry, rrz):
    """dF = T (delta x n_T) at the hub, delta = (tilt_x, tilt_y, 0) rad (paper sec. VI)."""
    dx_, dy_, dz_ = cross(tilt_x, tilt_y, 0.0, nx, ny, nz)
    fx, fy, fz = thrust * dx_, thrust * dy_, thrust * dz_
    mx, my, mz = cross(rrx, rry, rrz, fx, fy, fz)
    return fx, fy, fz, mx, my, mz


@njit(cache=True, inline="always")
def yaw_torque_load(c_q, omega, nx, ny, nz):
    """M = -c_q Omega^2 n_T, the coaxial pair's net drag torque (Coleman 1997)."""
    c = -c_q * omega * omega
    return 0.0, 0.0, 0.0, c * nx, c * ny, c * nz


@njit(cache=True)
def hardening_cushion_load(k3, Z0, T, verts, idx, n_active, cgx, cgy, cgz):
    """F_i = -k3 d_i^3 along the inertial vertical at every vertex d_i into the ground (Gibson & Ashby 1997)."""
    zbx, zby, zbz = T[6], T[7], T[8]  # inertial z axis in body axes
    csum = sx = sy = sz = 0.0
    for ii in range(n_active):
        i = idx[ii]
        rx, ry, rz = verts[i, 0] - cgx, verts[i, 1] - cgy, verts[i, 2] - cgz
        d = Z0 + (rx * zbx + ry * zby + rz * zbz)
        if d > 0.0:
            c = -k3 * d**3
            csum += c
            sx += c * rx
            sy += c * ry
            sz += c * rz
    mx, my, mz = cross(sx, sy, sz, zbx, zby, zbz)  # sum_i r_i x (c_i zb) = (sum_i c_i r_i) x zb
    return csum * zbx, csum * zby, csum * zbz, mx, my, mz


@njit(cache=True, inline="always")
def room_draft_load(wind_x, wind_y, rho, S, cd, T, u, v, w, p, q, r, rcx, rcy, rcz):
    """Eq. 9 on the airspeed: F = -1/2 rho S C_D (|v_rel| v_rel - |v| v) at the CP, v_rel = v - T_IB^T wind."""
    ox, oy, oz = cross(p, q, r, rcx, rcy, rcz)
    vx, vy, vz = u + ox, v + oy, w + oz
    relx = vx - (T[0] * wind_x + T[3] * wind_y)
    rely = vy - (T[1] * wind_x + T[4] * wind_y)
    relz = vz - (T[2] * wind_x + T[5] * wind_y)
    qd = 0.5 * rho * cd * S
    nrel = math.sqrt(relx * relx + rely * rely + relz * relz)
    nv = math.sqrt(vx * vx + vy * vy + vz * vz)
    fx = -qd * (nrel * relx - nv * vx)
    fy = -qd * (nrel * rely - nv * vy)
    fz = -qd * (nrel * relz - nv * vz)
    mx, my, mz = cross(rcx, rcy, rcz, fx, fy, fz)
    return fx, fy, fz, mx, my, mz


@njit(cache=True, inline="always")
def battery_sag_factor(r_int, current, v_batt):
    """Share of the commanded speed the motor reaches at current I (A): 1 - R_int I / V_batt (Tremblay & Dessaint 2009), >= 0."""
    ratio = 1.0 - r_int * current / v_batt
    return ratio if ratio > 0.0 else 0.0  # the pack cannot drive the motor backwards


@njit(cache=True, inline="always")
def motor_target(prm, eff, rotor_cmd, current):
    """Speed (rad/s) the motor + ESC drive toward: the command, lowered by the library's battery sag if it is on."""
    if eff[E_SAG] != 0.0 and rotor_cmd > 0.0:
        return rotor_cmd * battery_sag_factor(eff[E_SAG_R], current, prm[V_BATT])
    return rotor_cmd


@njit(cache=True, inline="always")
def motor_rate(prm, target, omega):
    """d(omega)/dt (rad/s^2) of the first-order motor + ESC toward target (rad/s): up and down time constants, the
    spin-up softly capped at 1 / inv_accel by the ESC's current limit (params/rotor.yaml motor_inv_accel; 0: none)."""
    if target >= omega:
        rate = (target - omega) / prm[TAU_UP]
        return rate / (1.0 + prm[INV_ACCEL] * rate)  # torque ~ current: a current cap caps the acceleration
    return (target - omega) / prm[TAU_DOWN]


@njit(cache=True)
def effect_loads(eff, x, omega, thrust, n, rr, rc, cd, current, prm, T, verts, idx, n_active, cg):
    """Summed force (N) and moment about the mass center (N m), body axes, of the library effects switched on in eff."""
    u, v, w, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
    nx, ny, nz = n
    rrx, rry, rrz = rr
    ox, oy, oz = cross(p, q, r, rrx, rry, rrz)
    vhx, vhy, vhz = u + ox, v + oy, w + oz  # hub velocity, body axes
    f0 = f1 = f2 = m0 = m1 = m2 = 0.0
    if eff[E_CLIMB] != 0.0:
        a0, a1, a2, b0, b1, b2 = climb_inflow_load(eff[E_CLIMB_K], thrust, nx, ny, nz, vhx, vhy, vhz, rrx, rry, rrz)
        f0, f1, f2, m0, m1, m2 = f0 + a0, f1 + a1, f2 + a2, m0 + b0, m1 + b1, m2 + b2
    if eff[E_DRAG] != 0.0:
        a0, a1, a2, b0, b1, b2 = rotor_drag_load(eff[E_DRAG_CH], omega, nx, ny, nz, vhx, vhy, vhz, rrx, rry, rrz)
        f0, f1, f2, m0, m1, m2 = f0 + a0, f1 + a1, f2 + a2, m0 + b0, m1 + b1, m2 + b2
    if eff[E_TILT] != 0.0:
        a0, a1, a2, b0, b1, b2 = thrust_misalignment_load(
            eff[E_TILT_X], eff[E_TILT_Y], thrust, nx, ny, nz, rrx, rry, rrz
        )
        f0, f1, f2, m0, m1, m2 = f0 + a0, f1 + a1, f2 + a2, m0 + b0, m1 + b1, m2 + b2
    if eff[E_YAW] != 0.0:
        a0, a1, a2, b0, b1, b2 = yaw_torque_load(eff[E_YAW_CQ], omega, nx, ny, nz)
        f0, f1, f2, m0, m1, m2 = f0 + a0, f1 + a1, f2 + a2, m0 + b0, m1 + b1, m2 + b2
    if eff[E_HARD] != 0.0 and n_active > 0:
        a0, a1, a2, b0, b1, b2 = hardening_cushion_load(
            eff[E_HARD_K3], x[2], T, verts, idx, n_active, cg[0], cg[1], cg[2]
        )
        f0, f1, f2, m0, m1, m2 = f0 + a0, f1 + a1, f2 + a2, m0 + b0, m1 + b1, m2 + b2
    if eff[E_DRAFT] != 0.0:
        a0, a1, a2, b0, b1, b2 = room_draft_load(
            eff[E_DRAFT_X], eff[E_DRAFT_Y], prm[RHO], prm[SREF], cd, T, u, v, w, p, q, r, rc[0], rc[1], rc[2]
        )
        f0, f1, f2, m0, m1, m2 = f0 + a0, f1 + a1, f2 + a2, m0 + b0, m1 + b1, m2 + b2
    # battery_sag adds no load: it lowers the motor's target speed (motor_target)
    return f0, f1, f2, m0, m1, m2


@njit(cache=True)
def active_index(active, idx):
    """idx[:n] = the vertices flagged in active; returns n."""
    n = 0
    for i in range(active.shape[0]):
        if active[i]:
            idx[n] = i
            n += 1
    return n


@njit(cache=True)
def clear_inactive(active, vdepth, vfn):
    """No depth or force for the vertices not near the ground (what the effects' snapshot reads)."""
    for i in range(active.shape[0]):
        if not active[i]:
            vdepth[i] = -1.0
            vfn[i] = 0.0


@njit(cache=True)
def contact_load(x, verts, active, prm, cgx, cgy, cgz, T, dx, vdepth, vfn, vvel):
    """Eqs. 20-40: Goyal soft contact with stick/slip at every active vertex; spring rates into dx.

    Returns the summed force (inertial, N), the moment about the mass center (body, N m),
    the number of vertices in contact and the smallest depth (m, > 0 is into the ground).
    """
    idx = np.empty(active.shape[0], dtype=np.int64)
    n_active = active_index(active, idx)
    clear_inactive(active, vdepth, vfn)
    return contact_load_idx(x, verts, idx, n_active, prm, cgx, cgy, cgz, T, dx, vdepth, vfn, vvel)


@njit(cache=True)
def contact_load_idx(x, verts, idx, n_active, prm, cgx, cgy, cgz, T, dx, vdepth, vfn, vvel):
    """contact_load over the active vertices idx[:n_active] (the others carry no force and no spring rates)."""
    k1n, k2n, c1n, c2n = prm[K1N], prm[K2N], prm[C1N], prm[C2N]
    k1t, k2t, c1t, c2t = prm[K1T], prm[K2T], prm[C1T], prm[C2T]
    mu = prm[MU]
    icn, ict = 1.0 / (c1n + c2n), 1.0 / (c1t + c2t)
    icstar = (c1t + c2t) / (c1t * c2t)  # 1 / c*, Eq. 27
    a2n, a1n = c2n * icn, c1n * icn  # the dampers' shares of Delta u_n (Eqs. 37-38)
    a2t, a1t = c2t * ict, c1t * ict
    Z0 = x[2]
    u, v, w, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
    fx_s = fy_s = fz_s = 0.0
    mx_s = my_s = mz_s = 0.0
    n_c = 0
    min_depth = 1e9
    if Z0 + prm[RMAX] < 0.0:  # the whole hull is above the ground (RMAX bounds its reach from the CG)
        return fx_s, fy_s, fz_s, mx_s, my_s, mz_s, n_c, -Z0 - prm[RMAX]
    for ii in range(n_active):
        i = idx[ii]
        b = N_RIGID + N_SPRING * i
        rx, ry, rz = verts[i, 0] - cgx, verts[i, 1] - cgy, verts[i, 2] - cgz
        depth = Z0 + T[6] * rx + T[7] * ry + T[8] * rz  # collision detection: z_I of the vertex
        vdepth[i] = depth
        if -depth < min_depth:
            min_depth = -depth
        for j in range(N_SPRING):
            dx[b + j] = 0.0
        vfn[i] = 0.0
        if depth <= 0.0:
            continue
        n_c += 1
        # velocity of the contact point, body then inertial (the ground is at rest: Delta u = u_1)
        ox, oy, oz = cross(p, q, r, rx, ry, rz)
        bu, bv, bw = u + ox, v + oy, w + oz
        dux = T[0] * bu + T[1] * bv + T[2] * bw
        duy = T[3] * bu + T[4] * bv + T[5] * bw
        duz = T[6] * bu + T[7] * bv + T[8] * bw
        vvel[i, 0], vvel[i, 1], vvel[i, 2] = dux, duy, duz
        s1n, s2n = x[b + 2], x[b + 5]  # normal springs live on n (the z axis)
        s1tx, s1ty, s2tx, s2ty = x[b + 6], x[b + 7], x[b + 9], x[b + 10]
        bn = (c2n * k1n * s1n - c1n * k2n * s2n + c1n * c2n * duz) * icn  # Eq. 28
        fn = -bn  # Eq. 25 (z down: a push out of the ground is negative)
        if fn > 0.0:
            fn = 0.0  # the ground pushes, never pulls (no adhesion)
        btx = (c2t * k1t * s1tx - c1t * k2t * s2tx + c1t * c2t * dux) * ict  # Eq. 29
        bty = (c2t * k1t * s1ty - c1t * k2t * s2ty + c1t * c2t * duy) * ict
        bt = math.sqrt(btx * btx + bty * bty)
        limit = mu * (-fn)
        if bt <= limit:  # stick: lambda = 0, Delta w_t = 0, F_t = -b_t (Eq. 26)
            ftx, fty = -btx, -bty
            dwx = dwy = 0.0
        else:  # slip: Eqs. 32-34
            scale = limit / bt  # = 1 / (1 + lambda c*)
            ftx, fty = -btx * scale, -bty * scale
            dwx, dwy = btx * (1.0 - scale) * icstar, bty * (1.0 - scale) * icstar  # Eq. 33
        # spring states, Eqs. 37-40
        en = (k1n * s1n + k2n * s2n) * icn
        dx[b + 2] = a2n * duz - en
        dx[b + 5] = -a1n * duz - en
        etx = (k1t * s1tx + k2t * s2tx) * ict
        ety = (k1t * s1ty + k2t * s2ty) * ict
        dx[b + 6] = a2t * (dux - dwx) - etx
        dx[b + 7] = a2t * (duy - dwy) - ety
        dx[b + 9] = -a1t * (dux - dwx) - etx
        dx[b + 10] = -a1t * (duy - dwy) - ety
        vfn[i] = -fn
        # Eq. 35 sum (inertial) and Eq. 36 moment (body)
        fx_s += ftx
        fy_s += fty
        fz_s += fn
        fbx = T[0] * ftx + T[3] * fty + T[6] * fn
        fby = T[1] * ftx + T[4] * fty + T[7] * fn
        fbz = T[2] * ftx + T[5] * fty + T[8] * fn
        cx_, cy_, cz_ = cross(rx, ry, rz, fbx, fby, fbz)
        mx_s += cx_
        my_s += cy_
        mz_s += cz_
    return fx_s, fy_s, fz_s, mx_s, my_s, mz_s, n_c, min_depth


@njit(cache=True)
def derivatives(x, a, rotor_cmd, psi_cmd, ext, prm, verts, active, dx, da, out, vdepth, vfn, vvel):
    """Time derivative of the state (dx) and actuator state (da); loads and diagnostics into out.

    ``ext`` holds the extra effects' force and moment (body axes), added to the baseline
    loads in the same sums (Eqs. 6-7). No library effect (see derivatives_effects).
    """
    derivatives_effects(x, a, rotor_cmd, psi_cmd, ext, prm, NO_EFFECTS, verts, active, dx, da, out, vdepth, vfn, vvel)


@njit(cache=True)
def derivatives_effects(x, a, rotor_cmd, psi_cmd, ext, prm, eff, verts, active, dx, da, out, vdepth, vfn, vvel):
    """derivatives with the library effects switched on in eff (dynamics.EFF_NAMES) in the load sums."""
    idx = np.empty(active.shape[0], dtype=np.int64)
    n_active = active_index(active, idx)
    clear_inactive(active, vdepth, vfn)
    rhs(x, a, rotor_cmd, psi_cmd, ext, prm, eff, verts, idx, n_active, dx, da, out, vdepth, vfn, vvel)


@njit(cache=True)
def rotor_lag_rates(phi_f, theta_f, phi_r, theta_r, psi_dot, tau, inertial):
    """Rates of the filtered tip-path-plane angles (rad/s): Eqs. 15-16, plus (weight ``inertial``) the Euler
    kinematics of the body's yaw rate ``psi_dot`` (Eq. 2, rad/s), which hold the filtered axis still in inertial
    space while the body turns about it. Eqs. 15-16 lag the body's Euler roll and pitch, which change when a tilted
    body yaws though its shaft stays put (phi' = psi' sin theta, theta' = -psi' tan phi cos theta for a turn about
    the shaft), so as printed a turn tilts the rotor against the body. The term fades out as the filtered axis
    nears the horizontal (|phi_F| 60 to 90 deg, where its Euler angles are singular; the rotor is stopped in a
    tip-over)."""
    dphi = -phi_r / tau  # Eq. 15
    dtheta = -theta_r / tau  # Eq. 16
    if inertial == 0.0:
        return dphi, dtheta
    cf = math.cos(phi_f)
    fade = min(max((cf - 0.5) / 0.2, 0.0), 1.0)
    if fade == 0.0:
        return dphi, dtheta
    k = inertial * fade * psi_dot
    return dphi + k * math.sin(theta_f), dtheta - k * math.sin(phi_f) / cf * math.cos(theta_f)


@njit(cache=True)
def rhs(x, a, rotor_cmd, psi_cmd, ext, prm, eff, verts, idx, n_active, dx, da, out, vdepth, vfn, vvel):
    """The right-hand side: dx, da and out at (x, a), contact at the vertices idx[:n_active], library effects of eff."""
    phi, theta, psi = x[3], x[4], x[5]
    u, v, w, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
    omega, psi_im = a[A_OMEGA], a[A_PSI]
    powered = rotor_cmd > 0.0
    mass_properties(prm, psi_im, out)
    m = out[OUT_MASS]
    cgx, cgy, cgz = out[OUT_CG], out[OUT_CG + 1], out[OUT_CG + 2]
    T = T_IB_elements(phi, theta, psi)

    # weight, Eq. 8
    xw, yw, zw = weight_load(m, prm[G], T)
    # body aerodynamics, Eqs. 9-12 (powered / unpowered C_D and CP, Table 1)
    cd = prm[CD_POW] if powered else prm[CD_UNPOW]
    cpwl = prm[CP_WL_POW] if powered else prm[CP_WL_UNPOW]
    rcx, rcy, rcz = prm[CP_X] - cgx, prm[CP_Y] - cgy, cpwl - cgz
    xb, yb, zb, lb, mb_, nb = body_aero_load(
        prm[RHO], prm[SREF], prm[DREF], cd, prm[CLP], prm[CMQ], prm[CNR], u, v, w, p, q, r, rcx, rcy, rcz
    )
    # rotor, Eqs. 13-19: tip-path-plane lag filters and thrust through T_BR
    rrx, rry, rrz = prm[R_X] - cgx, prm[R_Y] - cgy, prm[R_Z] - cgz
    hub_z = x[2] + T[6] * rrx + T[7] * rry + T[8] * rrz
    thrust, ge = rotor_thrust(prm, omega, -hub_z)
    phi_r = wrap_angle(x[12] - phi)  # Eq. 17 (wrapped: phi jumps by 2 pi across +-180 deg)
    theta_r = x[13] - theta  # Eq. 18
    xr, yr, zr, lr, mr, nr, tdx, tdy, tdz = rotor_load(thrust, phi_r, theta_r, rrx, rry, rrz)
    # contact, Eqs. 20-36
    fcx, fcy, fcz, lc, mc, nc, n_c, min_depth = contact_load_idx(
        x, verts, idx, n_active, prm, cgx, cgy, cgz, T, dx, vdepth, vfn, vvel
    )
    xc = T[0] * fcx + T[3] * fcy + T[6] * fcz  # Eq. 35: T_BI = T_IB^T
    yc = T[1] * fcx + T[4] * fcy + T[7] * fcz
    zc = T[2] * fcx + T[5] * fcy + T[8] * fcz

    current = prm[I_0] + prm[I_LIN] * abs(omega) + prm[I_QUAD] * omega * omega if powered else 0.0
    # extra effects: the library's compiled, plus ext (asked from Python)
    xe, ye, ze, le, me, ne = effect_loads(
        eff,
        x,
        omega,
        thrust,
        (tdx, tdy, tdz),
        (rrx, rry, rrz),
        (rcx, rcy, rcz),
        cd,
        current,
        prm,
        T,
        verts,
        idx,
        n_active,
        (cgx, cgy, cgz),
    )
    xe, ye, ze, le, me, ne = xe + ext[0], ye + ext[1], ze + ext[2], le + ext[3], me + ext[4], ne + ext[5]

    # sums, Eqs. 6-7 (extra effects enter the same sums)
    X = xw + xb + xr + xc + xe
    Y = yw + yb + yr + yc + ye
    Z = zw + zb + zr + zc + ze
    L = lb + lr + lc + le
    M = mb_ + mr + mc + me
    N = nb + nr + nc + ne

    # kinematics, Eqs. 1-2
    dx[0] = T[0] * u + T[1] * v + T[2] * w
    dx[1] = T[3] * u + T[4] * v + T[5] * w
    dx[2] = T[6] * u + T[7] * v + T[8] * w
    ct = math.sqrt(T[7] * T[7] + T[8] * T[8])  # c_theta >= 0 (pitch within +-90 deg), from T_IB's third row
    if ct < 1e-9:  # Eq. 2 is singular at pitch +-90 deg; the integrator uses quaternions (rk4_step)
        ct = 1e-9
    sf, cf = T[7] / ct, T[8] / ct
    tt = -T[6] / ct
    dx[3] = p + (q * sf + r * cf) * tt
    dx[4] = q * cf - r * sf
    dx[5] = (q * sf + r * cf) / ct
    # tip-path-plane lag filters, Eqs. 15-16 (with the yaw rate just found, where Eq. 2 is not singular)
    psi_dot = dx[5] if ct >= 1e-6 else 0.0
    dx[12], dx[13] = rotor_lag_rates(x[12], x[13], phi_r, theta_r, psi_dot, prm[TAU], prm[LAG_INERTIAL])
    # translational dynamics, Eq. 4
    wx, wy, wz = cross(p, q, r, u, v, w)
    dx[6] = X / m - wx
    dx[7] = Y / m - wy
    dx[8] = Z / m - wz
    # rotational dynamics, Eq. 5: [I]^-1 ({L M N} - omega x [I] omega)
    ixx, ixy, ixz = out[OUT_I], out[OUT_I + 1], out[OUT_I + 2]
    iyy, iyz, izz = out[OUT_I + 3], out[OUT_I + 4], out[OUT_I + 5]
    hx = ixx * p + ixy * q + ixz * r
    hy = ixy * p + iyy * q + iyz * r
    hz = ixz * p + iyz * q + izz * r
    gx, gy, gz = cross(p, q, r, hx, hy, hz)
    dx[9], dx[10], dx[11] = inertia_solve(out, L - gx, M - gy, N - gz)

    # actuators: motor + ESC (first order), rotor phase, battery charge, internal-mass servo
    da[A_OMEGA] = motor_rate(prm, motor_target(prm, eff, rotor_cmd, current), omega)
    da[A_PHASE] = omega
    da[A_CHARGE] = current
    rate = (psi_cmd - psi_im) / prm[SERVO_TAU]
    if rate > prm[SERVO_RATE]:
        rate = prm[SERVO_RATE]
    elif rate < -prm[SERVO_RATE]:
        rate = -prm[SERVO_RATE]
    da[A_PSI] = rate

    out[O_THRUST] = thrust
    out[O_POWER] = current * prm[V_BATT]
    out[O_CURRENT] = current
    out[O_NC] = n_c
    out[O_HEIGHT] = -hub_z
    out[O_TDIR], out[O_TDIR + 1], out[O_TDIR + 2] = tdx, tdy, tdz
    out[O_RR], out[O_RR + 1], out[O_RR + 2] = rrx, rry, rrz
    out[O_RCP], out[O_RCP + 1], out[O_RCP + 2] = rcx, rcy, rcz
    out[O_CD] = cd
    out[O_FC], out[O_FC + 1], out[O_FC + 2] = xc, yc, zc
    out[O_MC], out[O_MC + 1], out[O_MC + 2] = lc, mc, nc
    out[O_F], out[O_F + 1], out[O_F + 2] = X, Y, Z
    out[O_M], out[O_M + 1], out[O_M + 2] = L, M, N
    out[O_MIN_DEPTH] = min_depth
    out[O_POWERED] = 1.0 if powered else 0.0
    out[O_GE] = ge
    out[O_EF], out[O_EF + 1], out[O_EF + 2] = xe, ye, ze
    out[O_EM], out[O_EM + 1], out[O_EM + 2] = le, me, ne


# ---- fixed-step RK4 ------------------------------------------------------------------------
OK, DIVERGED_NONFINITE, DIVERGED_RUNAWAY = 0, 1, 2


@njit(cache=True)
def mark_active(x, a, dt, prm, verts, rmax, active, out):
    """Vertices that may touch the ground during the next step (depth within the motion bound)."""
    idx = np.empty(verts.shape[0], dtype=np.int64)
    return mark_idx(x, a, dt, prm, verts, rmax, active, idx, out)


@njit(cache=True, inline="always")
def motion_margin(x, dt, rmax):
    """How far (m) any hull point can move in dt: twice the speed bound |v| + |omega| rmax, plus 0.1 mm."""
    speed = math.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2) + math.sqrt(x[9] ** 2 + x[10] ** 2 + x[11] ** 2) * rmax
    return 2.0 * speed * dt + 1e-4


@njit(cache=True)
def mark_idx(x, a, dt, prm, verts, rmax, active, idx, out):
    """mark_active, the marked vertices also listed in idx[:n]; returns n."""
    mass_properties(prm, a[A_PSI], out)
    cgx, cgy, cgz = out[OUT_CG], out[OUT_CG + 1], out[OUT_CG + 2]
    margin = motion_margin(x, dt, rmax)
    n_active = 0
    if x[2] + rmax < -margin:  # the whole hull is higher than it can fall in one step
        for i in range(verts.shape[0]):
            active[i] = False
        return 0
    T = T_IB_elements(x[3], x[4], x[5])
    for i in range(verts.shape[0]):
        rx, ry, rz = verts[i, 0] - cgx, verts[i, 1] - cgy, verts[i, 2] - cgz
        depth = x[2] + T[6] * rx + T[7] * ry + T[8] * rz
        active[i] = depth > -margin
        if active[i]:
            idx[n_active] = i
            n_active += 1
    return n_active


@njit(cache=True)
def _axpy_active(dst, x, h, k, n_active, idx):
    """dst = x + h k on the rigid states and the springs of the active vertices idx[:n_active]."""
    for j in range(N_RIGID):
        dst[j] = x[j] + h * k[j]
    for ii in range(n_active):
        b = N_RIGID + N_SPRING * idx[ii]
        for j in range(b, b + N_SPRING):
            dst[j] = x[j] + h * k[j]


@njit(cache=True)
def stage_attitude_rate(xt, qt, kq):
    """kq = dq/dt at a stage: the stage quaternion qt turned by the stage's body rates."""
    d = quat_rate(qt[0], qt[1], qt[2], qt[3], xt[9], xt[10], xt[11])
    for j in range(4):
        kq[j] = d[j]


@njit(cache=True)
def stage_state(xt, at, qt, x, a, q0, h, k, ka, kq, n_active, idx):
    """An RK4 stage: xt = x + h k (springs of active vertices only), at = a + h ka, qt = q0 + h kq, Euler angles from qt."""
    _axpy_active(xt, x, h, k, n_active, idx)
    for j in range(a.shape[0]):
        at[j] = a[j] + h * ka[j]
    for j in range(4):
        qt[j] = q0[j] + h * kq[j]
    xt[3], xt[4], xt[5] = euler_from_quat(qt[0], qt[1], qt[2], qt[3])


@njit(cache=True)
def finish_step(x, a, q0, dt, ks, kas, kqs, n_active, idx, prm, verts, out):
    """x, a += dt/6 (k1 + 2 k2 + 2 k3 + k4); the attitude from the quaternion; springs of released vertices reset."""
    c = dt / 6.0
    for j in range(N_RIGID):
        x[j] += c * (ks[0, j] + 2.0 * ks[1, j] + 2.0 * ks[2, j] + ks[3, j])
    for ii in range(n_active):
        b = N_RIGID + N_SPRING * idx[ii]
        for j in range(b, b + N_SPRING):
            x[j] += c * (ks[0, j] + 2.0 * ks[1, j] + 2.0 * ks[2, j] + ks[3, j])
    for j in range(a.shape[0]):
        a[j] += c * (kas[0, j] + 2.0 * kas[1, j] + 2.0 * kas[2, j] + kas[3, j])
    qw = q0[0] + c * (kqs[0, 0] + 2.0 * kqs[1, 0] + 2.0 * kqs[2, 0] + kqs[3, 0])
    qx = q0[1] + c * (kqs[0, 1] + 2.0 * kqs[1, 1] + 2.0 * kqs[2, 1] + kqs[3, 1])
    qy = q0[2] + c * (kqs[0, 2] + 2.0 * kqs[1, 2] + 2.0 * kqs[2, 2] + kqs[3, 2])
    qz = q0[3] + c * (kqs[0, 3] + 2.0 * kqs[1, 3] + 2.0 * kqs[2, 3] + kqs[3, 3])
    x[3], x[4], x[5] = euler_from_quat(qw, qx, qy, qz)
    x[12] = wrap_angle(x[12])
    if n_active:
        reset_released_idx(x, a, prm, verts, idx, n_active, out)


@njit(cache=True)
def reset_released(x, a, prm, verts, active, out):
    """Zero the springs of vertices that left the ground (a new contact episode starts from rest)."""
    idx = np.empty(active.shape[0], dtype=np.int64)
    reset_released_idx(x, a, prm, verts, idx, active_index(active, idx), out)


@njit(cache=True)
def reset_released_idx(x, a, prm, verts, idx, n_active, out):
    """reset_released over the active vertices idx[:n_active]."""
    mass_properties(prm, a[A_PSI], out)
    cgx, cgy, cgz = out[OUT_CG], out[OUT_CG + 1], out[OUT_CG + 2]
    T = T_IB_elements(x[3], x[4], x[5])
    for ii in range(n_active):
        i = idx[ii]
        rx, ry, rz = verts[i, 0] - cgx, verts[i, 1] - cgy, verts[i, 2] - cgz
        if x[2] + T[6] * rx + T[7] * ry + T[8] * rz <= 0.0:
            b = N_RIGID + N_SPRING * i
            for j in range(b, b + N_SPRING):
                x[j] = 0.0


@njit(cache=True)
def check_state(x, a, max_speed, max_rate):
    """OK, or why the integration diverged."""
    for j in range(N_RIGID):
        if not math.isfinite(x[j]):
            return DIVERGED_NONFINITE
    for j in range(a.shape[0]):
        if not math.isfinite(a[j]):
            return DIVERGED_NONFINITE
    if x[6] ** 2 + x[7] ** 2 + x[8] ** 2 > max_speed**2:
        return DIVERGED_RUNAWAY
    if x[9] ** 2 + x[10] ** 2 + x[11] ** 2 > max_rate**2:
        return DIVERGED_RUNAWAY
    return OK


@njit(cache=True)
def rk4_step(x, a, dt, rotor_cmd, psi_cmd, ext, prm, eff, verts, rmax, active, idx, ws, wq, out, vdepth, vfn, vvel):
    """One classical RK4 step of x and a in place, the attitude carried as a quaternion; ws (9, n), wq (6, 4) work space."""
    return rk4_step_from(
        x, a, dt, rotor_cmd, psi_cmd, ext, prm, eff, verts, rmax, active, idx, ws, wq, out, vdepth, vfn, vvel, -1
    )


@njit(cache=True)
def rk4_step_from(
    x, a, dt, rotor_cmd, psi_cmd, ext, prm, eff, verts, rmax, active, idx, ws, wq, out, vdepth, vfn, vvel, k1_n
):
    """rk4_step; k1_n >= 0: the active set (idx[:k1_n]) and the first stage (ws[0], ws[5]) are already those of (x, a)."""
    nx, na = x.shape[0], a.shape[0]
    ks, xt = ws[0:4, :nx], ws[4, :nx]
    kas, at = ws[5:9, :na], ws[4, nx : nx + na]
    kqs, q0, qt = wq[0:4], wq[4], wq[5]
    q0[0], q0[1], q0[2], q0[3] = quat_from_euler(x[3], x[4], x[5])
    h = 0.5 * dt
    if k1_n >= 0:
        n_active = k1_n
    else:
        n_active = mark_idx(x, a, dt, prm, verts, rmax, active, idx, out)
        rhs(x, a, rotor_cmd, psi_cmd, ext, prm, eff, verts, idx, n_active, ks[0], kas[0], out, vdepth, vfn, vvel)
    stage_attitude_rate(x, q0, kqs[0])
    for s, hs in ((1, h), (2, h), (3, dt)):
        stage_state(xt, at, qt, x, a, q0, hs, ks[s - 1], kas[s - 1], kqs[s - 1], n_active, idx)
        rhs(xt, at, rotor_cmd, psi_cmd, ext, prm, eff, verts, idx, n_active, ks[s], kas[s], out, vdepth, vfn, vvel)
        stage_attitude_rate(xt, qt, kqs[s])
    finish_step(x, a, q0, dt, ks, kas, kqs, n_active, idx, prm, verts, out)
    return check_state(x, a, 1e300, 1e300)


@njit(cache=True)
def record_point(
    k,
    x,
    a,
    dt,
    rotor_cmd,
    psi_cmd,
    ext,
    prm,
    eff,
    verts,
    rmax,
    ws,
    out,
    vdepth,
    vfn,
    vvel,
    rec_x,
    rec_a,
    rec_out,
    rec_cmd,
    active,
    idx,
    in_flight,
):
    """Record row k: the rigid and actuator states, the commands and the diagnostics at that state.

    in_flight: a state inside a step clear of the ground (x holds the rigid states only; no vertex is near).
    Returns the active set's size (idx[:n]); the slopes at the state are left in ws[0], ws[5].
    """
    for j in range(N_RIGID):
        rec_x[k, j] = x[j]
    for j in range(a.shape[0]):
        rec_a[k, j] = a[j]
    n_active = (
        0 if in_flight else mark_idx(x, a, dt, prm, verts, rmax, active, idx, out)
    )  # the set a step from here would use
    rhs(
        x,
        a,
        rotor_cmd,
        psi_cmd,
        ext,
        prm,
        eff,
        verts,
        idx,
        n_active,
        ws[0, : x.shape[0]],
        ws[5, : a.shape[0]],
        out,
        vdepth,
        vfn,
        vvel,
    )
    for j in range(out.shape[0]):
        rec_out[k, j] = out[j]
    rec_cmd[k, 0] = rotor_cmd
    rec_cmd[k, 1] = psi_cmd
    return n_active


# ---- step control in flight: Dormand-Prince 5(4) ---------------------------------------------
# Hand-written (not scipy's solve_ivp) because it runs inside the compiled loop, beside the
# contact steps. Tableau of Dormand & Prince, J. Comput. Appl. Math. 6 (1980); the 4th-order
# continuous extension of Shampine, Math. Comp. 46 (1986) as scipy.integrate.RK45.P holds it
# (test_dynamics checks all of them against scipy's).
DP_A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [1 / 5, 0.0, 0.0, 0.0, 0.0],
        [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
        [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    ]
)
DP_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
DP_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
DP_P = np.array(
    [
        [1.0, -2.8535800653862835, 3.0717434641059005, -1.1270175653862835],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 4.023133379230305, -6.249321565289, 2.675424484351598],
        [0.0, -3.7324019615885042, 10.068970589843675, -5.685526961588504],
        [0.0, 2.5548038301849423, -6.399112377351017, 3.5219323679207912],
        [0.0, -1.3744241142186024, 3.272657752246729, -1.7672812570757455],
        [0.0, 1.3824689317781436, -3.764937863556287, 2.382468931778144],
    ]
)
#: flight state of the step control: rigid 0-13 (3-5 unused: the attitude is the quaternion), actuators, quaternion
NY = N_RIGID + N_AUX + 4
Y_A, Y_Q = N_RIGID, N_RIGID + N_AUX
#: the step-control settings (Simulator packs them from params/integrator.yaml): steps, tolerances per state
CTL_MAX_STEPS, CTL_RTOL, CTL_ATOL = 0, 1, 2
N_CTL = CTL_ATOL + NY
#: work space of the step control: 7 stages, y0, y1, a stage, error; and the x and a of a stage
WA_ROWS = 11


@njit(cache=True, inline="always")
def clear_of_ground(x, h, rmax):
    """True when no hull point can reach the ground within h (s): the mark_active bound with dt = h."""
    return x[2] + rmax < -motion_margin(x, h, rmax)


@njit(cache=True)
def flight_rhs(y, rotor_cmd, psi_cmd, ext, prm, eff, verts, idx, xt, at, dxt, dat, out, vdepth, vfn, vvel, k):
    """k = dy/dt of the flight state y (no vertex near the ground: the springs rest)."""
    for j in range(N_RIGID):
        xt[j] = y[j]
    xt[3], xt[4], xt[5] = euler_from_quat(y[Y_Q], y[Y_Q + 1], y[Y_Q + 2], y[Y_Q + 3])
    for j in range(N_AUX):
        at[j] = y[Y_A + j]
    rhs(xt, at, rotor_cmd, psi_cmd, ext, prm, eff, verts, idx, 0, dxt, dat, out, vdepth, vfn, vvel)
    for j in range(N_RIGID):
        k[j] = dxt[j]
    k[3] = k[4] = k[5] = 0.0
    for j in range(N_AUX):
        k[Y_A + j] = dat[j]
    d = quat_rate(y[Y_Q], y[Y_Q + 1], y[Y_Q + 2], y[Y_Q + 3], xt[9], xt[10], xt[11])
    for j in range(4):
        k[Y_Q + j] = d[j]


@njit(cache=True)
def dp_step(h, rotor_cmd, psi_cmd, ext, prm, eff, verts, idx, wa, xt, at, dxt, dat, out, vdepth, vfn, vvel, ctl):
    """One Dormand-Prince 5(4) step of h from wa[7] (its slope in wa[0]) to wa[8]; returns the scaled error (<= 1: accept)."""
    K, y0, y1, ys, err = wa[0:7], wa[7], wa[8], wa[9], wa[10]
    for s in range(1, 7):
        for j in range(NY):
            acc = 0.0
            for i in range(s):
                acc += (DP_A[s, i] if s < 6 else DP_B[i]) * K[i, j]
            ys[j] = y0[j] + h * acc
        if s == 6:
            for j in range(NY):
                y1[j] = ys[j]
        flight_rhs(ys, rotor_cmd, psi_cmd, ext, prm, eff, verts, idx, xt, at, dxt, dat, out, vdepth, vfn, vvel, K[s])
    e_max = 0.0
    rtol = ctl[CTL_RTOL]
    for j in range(NY):
        atol = ctl[CTL_ATOL + j]
        if atol <= 0.0:  # not a controlled state (the Euler angles: the quaternion carries the attitude)
            continue
        acc = 0.0
        for i in range(7):
            acc += DP_E[i] * K[i, j]
        err[j] = h * acc
        e = abs(err[j]) / (atol + rtol * max(abs(y0[j]), abs(y1[j])))
        if not e <= e_max:  # NaN counts as a failure
            e_max = e if math.isfinite(e) else 1e300
    return e_max


@njit(cache=True)
def dense_state(theta, h, wa, xt, at):
    """The state at y0 + theta h (0 < theta <= 1) inside the last step, from the continuous extension, into xt, at."""
    K, y0, ys = wa[0:7], wa[7], wa[9]
    t1, t2, t3, t4 = theta, theta * theta, theta**3, theta**4
    for j in range(NY):
        acc = 0.0
        for i in range(7):
            acc += K[i, j] * (DP_P[i, 0] * t1 + DP_P[i, 1] * t2 + DP_P[i, 2] * t3 + DP_P[i, 3] * t4)
        ys[j] = y0[j] + h * acc
    for j in range(N_RIGID):
        xt[j] = ys[j]
    xt[3], xt[4], xt[5] = euler_from_quat(ys[Y_Q], ys[Y_Q + 1], ys[Y_Q + 2], ys[Y_Q + 3])
    for j in range(N_AUX):
        at[j] = ys[Y_A + j]


@njit(cache=True)
def load_flight_state(x, a, wa):
    """wa[7] = the flight state y of (x, a)."""
    y0 = wa[7]
    for j in range(N_RIGID):
        y0[j] = x[j]
    for j in range(N_AUX):
        y0[Y_A + j] = a[j]
    y0[Y_Q], y0[Y_Q + 1], y0[Y_Q + 2], y0[Y_Q + 3] = quat_from_euler(x[3], x[4], x[5])


@njit(cache=True)
def accept_flight_step(x, a, wa):
    """x, a = the end of the step (wa[8]); wa[0] = its slope (first same as last)."""
    y1 = wa[8]
    for j in range(N_RIGID):
        x[j] = y1[j]
    x[3], x[4], x[5] = euler_from_quat(y1[Y_Q], y1[Y_Q + 1], y1[Y_Q + 2], y1[Y_Q + 3])
    x[12] = wrap_angle(x[12])
    for j in range(N_AUX):
        a[j] = y1[Y_A + j]
    for j in range(NY):
        wa[0, j] = wa[6, j]


@njit(cache=True)
def run_schedule(
    x,
    a,
    prm,
    eff,
    verts,
    rmax,
    active,
    idx,
    ws,
    wq,
    out,
    vdepth,
    vfn,
    vvel,
    n_total,
    dt,
    step0,
    cmd_step,
    cmd_rotor,
    cmd_psi,
    rec_every,
    rec_x,
    rec_a,
    rec_out,
    rec_cmd,
    rec_start,
    max_speed,
    max_rate,
    ctl,
    wa,
    steplog,
):
    """n_total steps of dt under piecewise-constant commands, recording every rec_every-th step.

    Command i acts from absolute step cmd_step[i] (sorted) on; the run starts at absolute step
    step0. Steps are RK4 of dt; with step control (ctl[CTL_MAX_STEPS] >= 2), while no hull
    vertex can reach the ground within the step, Dormand-Prince steps of whole multiples of dt
    under the error estimate instead, never across a command change (so every step starts
    and ends on the dt grid and the contact steps are the fixed ones); records inside a big
    step come from its continuous extension. steplog rows get (first step, steps) of each big
    step. Returns (steps done, status, next record row, step-log rows).
    """
    ext = np.zeros(6)
    k = rec_start
    n_log = 0
    n_cmd = cmd_step.shape[0]
    nv = verts.shape[0]
    rec_active = np.empty(nv, dtype=np.bool_)
    rec_idx = np.empty(nv, dtype=np.int64)
    max_n = int(ctl[CTL_MAX_STEPS]) if ctl.shape[0] > 0 else 1
    xt = np.zeros(N_RIGID)
    at, dxt, dat = np.zeros(N_AUX), np.zeros(N_RIGID), np.zeros(N_AUX)
    n_try = max_n
    fsal = False  # wa[0] holds the slope at the current state
    k1_n = -1  # >= 0: the last record left the active set and the first RK4 stage of the current state
    ic = 0
    s = 0
    while s < n_total:
        while ic + 1 < n_cmd and cmd_step[ic + 1] <= step0 + s:
            ic += 1
            fsal = False
            k1_n = -1
        rotor_cmd, psi_cmd = cmd_rotor[ic], cmd_psi[ic]
        seg_end = n_total
        if ic + 1 < n_cmd and cmd_step[ic + 1] - step0 < seg_end:
            seg_end = cmd_step[ic + 1] - step0
        n = 1
        if max_n >= 2 and seg_end - s >= 2 and clear_of_ground(x, 2 * dt, rmax):
            # the largest h clear of the ground, the command change and the step limit
            speed = motion_margin(x, 1.0, rmax) - 1e-4
            room = -(x[2] + rmax) - 1e-4
            n_room = max_n if speed * dt * max_n < room else int(room / (speed * dt))
            n = min(n_try, max_n, seg_end - s, n_room)
            if n >= 2:
                load_flight_state(x, a, wa)
                if not fsal:
                    flight_rhs(
                        wa[7],
                        rotor_cmd,
                        psi_cmd,
                        ext,
                        prm,
                        eff,
                        verts,
                        idx,
                        xt,
                        at,
                        dxt,
                        dat,
                        out,
                        vdepth,
                        vfn,
                        vvel,
                        wa[0],
                    )
                else:  # the slope of the last step's end, but of this quaternion (same attitude, renormalised)
                    y0 = wa[7]
                    d = quat_rate(y0[Y_Q], y0[Y_Q + 1], y0[Y_Q + 2], y0[Y_Q + 3], x[9], x[10], x[11])
                    for j in range(4):
                        wa[0, Y_Q + j] = d[j]
            while n >= 2:
                h = n * dt
                e = dp_step(
                    h, rotor_cmd, psi_cmd, ext, prm, eff, verts, idx, wa, xt, at, dxt, dat, out, vdepth, vfn, vvel, ctl
                )
                y1 = wa[8]
                clear = y1[2] + rmax < -motion_margin(y1, h, rmax)  # the bound holds from the end as well
                factor = 0.9 * e**-0.2 if e > 0.0 else 5.0
                factor = min(max(factor, 0.2), 5.0)
                if e <= 1.0 and clear:
                    n_try = max(int(n * factor), 2)
                    break
                n = int(n * min(factor, 0.9)) if clear else n // 2
            if n >= 2:  # accepted: records inside the step from the continuous extension, then the end state
                if rec_every > 0:
                    r = (s // rec_every + 1) * rec_every
                    while r < s + n and k < rec_x.shape[0]:
                        dense_state((r - s) / n, h, wa, xt, at)
                        record_point(
                            k,
                            xt,
                            at,
                            dt,
                            rotor_cmd,
                            psi_cmd,
                            ext,
                            prm,
                            eff,
                            verts,
                            rmax,
                            ws,
                            out,
                            vdepth,
                            vfn,
                            vvel,
                            rec_x,
                            rec_a,
                            rec_out,
                            rec_cmd,
                            rec_active,
                            rec_idx,
                            True,
                        )
                        k += 1
                        r += rec_every
                accept_flight_step(x, a, wa)
                fsal = True
                if n_log < steplog.shape[0]:
                    steplog[n_log, 0] = step0 + s
                    steplog[n_log, 1] = n
                    n_log += 1
                status = OK
            else:
                n = 1
                n_try = max_n
        if n == 1:
            fsal = False
            status = rk4_step_from(
                x,
                a,
                dt,
                rotor_cmd,
                psi_cmd,
                ext,
                prm,
                eff,
                verts,
                rmax,
                active,
                idx,
                ws,
                wq,
                out,
                vdepth,
                vfn,
                vvel,
                k1_n,
            )
        s += n
        k1_n = -1
        if status == OK:
            status = check_state(x, a, max_speed, max_rate)
        if status != OK:
            return s, status, k, n_log
        if rec_every > 0 and s % rec_every == 0 and k < rec_x.shape[0]:
            k1_n = record_point(
                k,
                x,
                a,
                dt,
                rotor_cmd,
                psi_cmd,
                ext,
                prm,
                eff,
                verts,
                rmax,
                ws,
                out,
                vdepth,
                vfn,
                vvel,
                rec_x,
                rec_a,
                rec_out,
                rec_cmd,
                active,
                idx,
                False,
            )
            k += 1
    return n_total, OK, k, n_log


@njit(cache=True)
def add_extra_loads(dx, out, force, moment):
    """Add an extra force (N) and moment (N m), body axes, to the accelerations of Eqs. 4-5 (linear in the loads)."""
    m = out[OUT_MASS]
    dx[6] += force[0] / m
    dx[7] += force[1] / m
    dx[8] += force[2] / m
    ax, ay, az = inertia_solve(out, moment[0], moment[1], moment[2])
    dx[9] += ax
    dx[10] += ay
    dx[11] += az
    for j in range(3):
        out[O_F + j] += force[j]
        out[O_M + j] += moment[j]
        out[O_EF + j] += force[j]
        out[O_EM + j] += moment[j]


@njit(cache=True)
def settle_relax(
    x,
    a,
    prm,
    eff,
    verts,
    rmax,
    active,
    idx,
    ws,
    wq,
    out,
    vdepth,
    vfn,
    vvel,
    dt,
    cmd_step,
    cmd_rotor,
    cmd_psi,
    max_speed,
    max_rate,
    ctl,
    wa,
    steplog,
    inertia,
    mass,
    n_chunk,
    n_relax,
    n_final,
):
    """Rest on the cushion by kinetic damping (dynamic relaxation): n_relax chunks of n_chunk steps at the one
    command, the body's velocities zeroed whenever its kinetic energy has passed a peak, then n_final steps.
    The same run_schedule calls as that many Simulator.advance calls, without the call overhead of each (a
    settle is a thousand chunks). Returns (steps done, status)."""
    empty = np.zeros((0, 0))
    e_prev = 0.0
    done = 0
    for it in range(n_relax + 1):
        steps = n_chunk if it < n_relax else n_final
        n, status, _k, _log = run_schedule(
            x, a, prm, eff, verts, rmax, active, idx, ws, wq, out, vdepth, vfn, vvel, steps, dt, 0,
            cmd_step, cmd_rotor, cmd_psi, 0, empty, empty, empty, empty, 0, max_speed, max_rate, ctl, wa, steplog,
        )  # fmt: skip
        done += n
        if status != OK or it == n_relax:
            return done, status
        e = 0.0  # kinetic energy, J: 1/2 w.I.w + 1/2 m v.v
        for i in range(3):
            e += 0.5 * mass * x[6 + i] * x[6 + i]
            for j in range(3):
                e += 0.5 * x[9 + i] * inertia[i, j] * x[9 + j]
        if e < e_prev:
            for i in range(6, 12):
                x[i] = 0.0
            e = 0.0
        e_prev = e
    return done, status
