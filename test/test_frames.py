"""Tests of rotochute_sim.model.frames: Eq. 3, Eqs. 46-48, Eq. 2 and the world/paper maps."""

import numpy as np
import pytest

from rotochute_sim.model import frames as fr

RNG = np.random.default_rng(1234)


THETA_MAX = np.deg2rad(89.0)


def _random_euler(n, theta_max=THETA_MAX):
    return np.column_stack(
        [RNG.uniform(-np.pi, np.pi, n), RNG.uniform(-theta_max, theta_max, n), RNG.uniform(-np.pi, np.pi, n)]
    )


def test_T_IB_orthonormal_det_one():
    e = _random_euler(200, theta_max=np.pi)
    T = fr.T_IB(e)
    assert T.shape == (200, 3, 3)
    eye = np.broadcast_to(np.eye(3), T.shape)
    np.testing.assert_allclose(T @ np.swapaxes(T, -1, -2), eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(T), 1.0, atol=1e-12)


def test_T_IB_is_yaw_pitch_roll_product():
    """Standard 3-2-1: T_IB = Rz(psi) Ry(theta) Rx(phi) (corrected Eq. 3)."""
    phi, theta, psi = 0.3, -0.4, 1.1
    c, s = np.cos, np.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(fr.T_IB(np.array([phi, theta, psi])), Rz @ Ry @ Rx, atol=1e-14)


def test_euler_round_trip_vectorized_and_single():
    e = _random_euler(500)
    np.testing.assert_allclose(fr.euler_from_T_IB(fr.T_IB(e)), e, atol=1e-10)
    one = np.array([0.1, 0.2, -2.9])
    out = fr.euler_from_T_IB(fr.T_IB(one))
    assert out.shape == (3,)
    np.testing.assert_allclose(out, one, atol=1e-12)


def test_euler_from_T_IB_clips_asin_argument():
    T = fr.T_IB(np.array([0.0, np.pi / 2, 0.0]))
    T[2, 0] = -1.0 - 1e-12  # round-off just outside [-1, 1]
    e = fr.euler_from_T_IB(T)
    assert np.all(np.isfinite(e))
    assert e[1] == pytest.approx(np.pi / 2)


def test_euler_rates_and_omega_are_inverse():
    e = _random_euler(300, theta_max=np.deg2rad(80))
    w = RNG.normal(size=(300, 3))
    np.testing.assert_allclose(fr.omega_from_euler_rates(e, fr.euler_rates(e, w)), w, atol=1e-9)
    ed = RNG.normal(size=(300, 3))
    np.testing.assert_allclose(fr.euler_rates(e, fr.omega_from_euler_rates(e, ed)), ed, atol=1e-9)


def test_euler_rates_broadcast_leading_axes():
    e = _random_euler(12, theta_max=1.0).reshape(3, 4, 3)
    w = RNG.normal(size=(3, 4, 3))
    assert fr.euler_rates(e, w).shape == (3, 4, 3)
    assert fr.omega_from_euler_rates(e, w).shape == (3, 4, 3)


def test_eq2_against_finite_difference_of_T_IB():
    """dT_IB/dt = T_IB [omega_B]x, checked independently by central differences."""
    h = 1e-6
    for _ in range(20):
        e = _random_euler(1, theta_max=np.deg2rad(80))[0]
        w = RNG.normal(size=3)
        ed = fr.euler_rates(e, w)
        dT = (fr.T_IB(e + h * ed) - fr.T_IB(e - h * ed)) / (2 * h)
        np.testing.assert_allclose(dT, fr.T_IB(e) @ fr.skew(w), atol=1e-7)


def test_quaternion_round_trip_and_meaning():
    e = _random_euler(400, theta_max=np.pi)
    T = fr.T_IB(e)
    q = fr.quat_world_from_T_IB(T)
    assert q.shape == (400, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    assert np.all(q[:, 3] >= 0)
    np.testing.assert_allclose(fr.T_IB_from_quat_world(q), T, atol=1e-10)
    # meaning: base_link -> world rotation equals D T_IB D
    R = fr.matrix_from_quat(q)
    np.testing.assert_allclose(R, fr.D @ T @ fr.D, atol=1e-10)


def test_quaternion_known_values():
    # identity attitude: base_link aligned with world
    np.testing.assert_allclose(fr.quat_world_from_T_IB(np.eye(3)), [0, 0, 0, 1], atol=1e-15)
    # paper yaw +90 deg (nose toward +y paper = right) is a -90 deg turn about world Z (up)
    q = fr.quat_world_from_T_IB(fr.T_IB(np.array([0, 0, np.pi / 2])))
    np.testing.assert_allclose(q, [0, 0, -np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    # 180 deg rotations (w = 0 branch)
    for e in ([np.pi, 0, 0], [0, 0, np.pi], [np.pi, 0, np.pi]):
        T = fr.T_IB(np.array(e, dtype=float))
        np.testing.assert_allclose(fr.T_IB_from_quat_world(fr.quat_world_from_T_IB(T)), T, atol=1e-12)


def test_world_paper_maps():
    v = RNG.normal(size=(5, 3))
    w = fr.paper_to_world(v)
    np.testing.assert_array_equal(w, np.column_stack([v[:, 0], -v[:, 1], -v[:, 2]]))
    np.testing.assert_array_equal(fr.world_to_paper(w), v)
    np.testing.assert_array_equal(fr.base_link_to_paper_body(fr.paper_body_to_base_link(v)), v)
    # altitude 1 m above ground: paper z = -1, world Z = +1
    np.testing.assert_array_equal(fr.paper_to_world(np.array([0.0, 0.0, -1.0])), [0.0, 0.0, 1.0])
    with pytest.raises(ValueError):
        fr.paper_to_world(np.zeros(2))


def test_world_vectors_consistent_with_quaternion():
    """Rotating a base_link vector by the quaternion equals mapping through the paper frames."""
    e = _random_euler(50)
    T = fr.T_IB(e)
    v_bl = RNG.normal(size=(50, 3))
    via_paper = fr.paper_to_world(np.einsum("nij,nj->ni", T, fr.base_link_to_paper_body(v_bl)))
    R = fr.matrix_from_quat(fr.quat_world_from_T_IB(T))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, v_bl), via_paper, atol=1e-12)


def test_tilt_is_the_angle_of_the_body_axis_from_the_vertical():
    """tilt(roll, pitch) against the body axis K_B turned into the inertial frame by T_IB (any yaw)."""
    rng = np.random.default_rng(4)
    eul = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], size=(50, 3))
    k_I = fr.T_IB(eul) @ np.array([0.0, 0.0, 1.0])
    expect = np.arccos(np.clip(k_I[:, 2], -1.0, 1.0))
    np.testing.assert_allclose(fr.tilt(eul[:, 0], eul[:, 1]), expect, atol=1e-12)
    assert fr.tilt(0.0, 0.0) == 0.0 and fr.tilt(np.pi, 0.0) == pytest.approx(np.pi)
