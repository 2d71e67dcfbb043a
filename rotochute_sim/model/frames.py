"""Frames and attitude kinematics of the hopping rotochute (paper Eqs. 1-3, 46-48).

Conventions (see docs/CONVENTIONS.md section 1):

* paper inertial ``I``: x range, y cross range, z **down**.
* paper body ``B``: I_B forward, J_B right, K_B down (along the vehicle axis).
* ROS/Vicon ``world``: X = x, Y = -y, Z = -z (up).  ROS ``base_link`` (FLU) is the
  paper body turned 180 deg about I_B.  Both maps are ``D = diag(1, -1, -1)``.

Euler angles are the standard aerospace 3-2-1 set ``(phi, theta, psi)`` in rad
(roll, pitch, yaw); ``T_IB`` maps body components to inertial components.
Every function here is pure numpy and vectorized over leading axes.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "D",
    "T_IB",
    "euler_from_T_IB",
    "euler_rates",
    "omega_from_euler_rates",
    "paper_to_world",
    "world_to_paper",
    "paper_body_to_base_link",
    "base_link_to_paper_body",
    "quat_world_from_T_IB",
    "T_IB_from_quat_world",
    "quat_from_matrix",
    "matrix_from_quat",
    "skew",
    "tilt",
    "wrap_angle",
]

#: The paper <-> world (and paper body <-> base_link) axis map, its own inverse.
D = np.diag([1.0, -1.0, -1.0])
_FLIP = np.array([1.0, -1.0, -1.0])


def _as3(v: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape (..., 3), got {a.shape}")
    return a


def T_IB(euler: np.ndarray) -> np.ndarray:
    """Body->inertial rotation matrix (Eq. 3, 3-2-1) from Euler angles (phi, theta, psi) in rad; shape (..., 3, 3)."""
    e = _as3(euler, "euler")
    phi, theta, psi = e[..., 0], e[..., 1], e[..., 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    T = np.empty(e.shape[:-1] + (3, 3))
    T[..., 0, 0] = ct * cp
    T[..., 0, 1] = sf * st * cp - cf * sp
    T[..., 0, 2] = cf * st * cp + sf * sp
    T[..., 1, 0] = ct * sp
    T[..., 1, 1] = sf * st * sp + cf * cp
    T[..., 1, 2] = cf * st * sp - sf * cp
    T[..., 2, 0] = -st
    T[..., 2, 1] = sf * ct
    T[..., 2, 2] = cf * ct
    return T


def euler_from_T_IB(T: np.ndarray) -> np.ndarray:
    """Euler angles (phi, theta, psi) in rad, each in (-pi, pi], from a body->inertial matrix (Eqs. 46-48); (3,3) or (N,3,3)."""
    M = np.asarray(T, dtype=float)
    if M.shape[-2:] != (3, 3):
        raise ValueError(f"T must have shape (..., 3, 3), got {M.shape}")
    theta = -np.arcsin(np.clip(M[..., 2, 0], -1.0, 1.0))  # Eq. 46: -asin(i_Bz)
    phi = np.arctan2(M[..., 2, 1], M[..., 2, 2])  # Eq. 47: j_Bz / k_Bz
    psi = np.arctan2(M[..., 1, 0], M[..., 0, 0])  # Eq. 48: i_By / i_Bx
    return np.stack([phi, theta, psi], axis=-1)


def euler_rates(euler: np.ndarray, omega_B: np.ndarray) -> np.ndarray:
    """Euler angle rates (phi_dot, theta_dot, psi_dot) in rad/s from body rates (p, q, r) in rad/s (Eq. 2); singular at theta = +-90 deg."""
    e = _as3(euler, "euler")
    w = _as3(omega_B, "omega_B")
    phi, theta = e[..., 0], e[..., 1]
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, tt = np.cos(theta), np.tan(theta)
    phi_dot = p + sf * tt * q + cf * tt * r
    theta_dot = cf * q - sf * r
    psi_dot = (sf * q + cf * r) / ct
    return np.stack(np.broadcast_arrays(phi_dot, theta_dot, psi_dot), axis=-1)


def omega_from_euler_rates(euler: np.ndarray, euler_dot: np.ndarray) -> np.ndarray:
    """Body angular rates (p, q, r) in rad/s from Euler angle rates in rad/s (inverse of Eq. 2; regular everywhere)."""
    e = _as3(euler, "euler")
    d = _as3(euler_dot, "euler_dot")
    phi, theta = e[..., 0], e[..., 1]
    fd, td, sd = d[..., 0], d[..., 1], d[..., 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    p = fd - st * sd
    q = cf * td + sf * ct * sd
    r = -sf * td + cf * ct * sd
    return np.stack(np.broadcast_arrays(p, q, r), axis=-1)


def tilt(roll: np.ndarray | float, pitch: np.ndarray | float) -> np.ndarray | float:
    """Angle of the body axis K_B from the vertical (rad) at roll and pitch (rad): cos tilt = cos(phi) cos(theta)."""
    return np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0))


def wrap_angle(a: np.ndarray | float, half_turn: float = np.pi) -> np.ndarray | float:
    """Angle(s) wrapped to [-half_turn, half_turn): rad by default, degrees with half_turn=180."""
    return (np.asarray(a, dtype=float) + half_turn) % (2.0 * half_turn) - half_turn


def paper_to_world(v: np.ndarray) -> np.ndarray:
    """Paper inertial components (x, y, z-down) to ROS/Vicon world components (X, Y, Z-up): (x, -y, -z); any unit."""
    return _as3(v, "v") * _FLIP


def world_to_paper(v: np.ndarray) -> np.ndarray:
    """ROS/Vicon world components (Z up) to paper inertial components (z down): (x, -y, -z); any unit."""
    return _as3(v, "v") * _FLIP


def paper_body_to_base_link(v: np.ndarray) -> np.ndarray:
    """Paper body components (FRD) to ROS base_link components (FLU): (x, -y, -z); any unit."""
    return _as3(v, "v") * _FLIP


def base_link_to_paper_body(v: np.ndarray) -> np.ndarray:
    """ROS base_link components (FLU) to paper body components (FRD): (x, -y, -z); any unit."""
    return _as3(v, "v") * _FLIP


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix [v]x with [v]x @ u = v x u; shape (..., 3, 3)."""
    a = _as3(v, "v")
    S = np.zeros(a.shape[:-1] + (3, 3))
    S[..., 0, 1] = -a[..., 2]
    S[..., 0, 2] = a[..., 1]
    S[..., 1, 0] = a[..., 2]
    S[..., 1, 2] = -a[..., 0]
    S[..., 2, 0] = -a[..., 1]
    S[..., 2, 1] = a[..., 0]
    return S


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (..., 3, 3); dimensionless."""
    M = np.asarray(R, dtype=float)
    if M.shape[-2:] != (3, 3):
        raise ValueError(f"R must have shape (..., 3, 3), got {M.shape}")
    m00, m11, m22 = M[..., 0, 0], M[..., 1, 1], M[..., 2, 2]
    # Four candidate magnitudes (4 q_i^2); pick the largest per sample for accuracy.
    t = np.stack([1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22, 1.0 + m00 + m11 + m22], axis=-1)
    k = np.argmax(t, axis=-1)
    s = 0.5 / np.sqrt(np.maximum(np.take_along_axis(t, k[..., None], -1)[..., 0], 1e-300))
    d21 = M[..., 2, 1] - M[..., 1, 2]
    d02 = M[..., 0, 2] - M[..., 2, 0]
    d10 = M[..., 1, 0] - M[..., 0, 1]
    s01 = M[..., 0, 1] + M[..., 1, 0]
    s02 = M[..., 0, 2] + M[..., 2, 0]
    s12 = M[..., 1, 2] + M[..., 2, 1]
    tk = np.take_along_axis(t, k[..., None], -1)[..., 0]
    cands = np.stack(
        [
            np.stack([tk, s01, s02, d21], -1),  # x largest
            np.stack([s01, tk, s12, d02], -1),  # y largest
            np.stack([s02, s12, tk, d10], -1),  # z largest
            np.stack([d21, d02, d10, tk], -1),  # w largest
        ],
        axis=-2,
    )
    q = np.take_along_axis(cands, k[..., None, None].repeat(4, -1), -2)[..., 0, :] * s[..., None]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (..., 3, 3) of a quaternion (x, y, z, w) (normalized here); dimensionless."""
    a = np.asarray(q, dtype=float)
    if a.shape[-1:] != (4,):
        raise ValueError(f"q must have shape (..., 4), got {a.shape}")
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    x, y, z, w = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    R = np.empty(a.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quat_world_from_T_IB(T: np.ndarray) -> np.ndarray:
    """Orientation (x, y, z, w) of base_link (FLU) in world (Z up), i.e. of D T_IB D, from a paper body->inertial matrix."""
    M = np.asarray(T, dtype=float)
    return quat_from_matrix(D @ M @ D)


def T_IB_from_quat_world(q: np.ndarray) -> np.ndarray:
    """Paper body->inertial matrix T_IB = D R D from the base_link orientation quaternion (x, y, z, w) in world."""
    return D @ matrix_from_quat(q) @ D
