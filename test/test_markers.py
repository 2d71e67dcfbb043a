"""Tests of rotochute_sim.sensing.markers: default layout, marker geometry, noise and occlusion."""

import numpy as np
import pytest
import yaml

from rotochute_sim.errors import ParamError, TrialError
from rotochute_sim.model import frames as fr
from rotochute_sim.sensing.markers import (
    MarkerLayout,
    add_vicon_noise,
    load_vicon_defaults,
    marker_positions_world,
    marker_positions_world_batch,
    markers_body_F,
    vicon_params_path,
)

CG_F = np.array([-0.33, 0.0, 20.0]) * 1e-2
RNG = np.random.default_rng(7)


def test_default_layout_matches_conventions():
    lay = MarkerLayout.default()
    assert lay.names == ("g1", "g2", "g3", "g4", "g5", "g6")
    np.testing.assert_allclose(lay.position_F("g1"), [0.0, -0.06, 0.21])
    np.testing.assert_allclose(lay.position_F("g2"), [0.06, 0.0, 0.21])
    np.testing.assert_allclose(lay.position_F("g3"), [0.0, 0.06, 0.21])
    np.testing.assert_allclose(lay.position_F("g6"), [0.0, 0.0, 0.005])
    assert lay.rotor_radius == pytest.approx(0.02)
    assert lay.rotor_wl == pytest.approx(0.14)
    assert lay.marker_diameter == pytest.approx(0.009)
    np.testing.assert_allclose(lay.marker_frame_in_body(), np.eye(3), atol=1e-15)


def test_vicon_yaml_entries_and_units():
    p = load_vicon_defaults()
    assert p["frame_rate"] == 500.0
    assert p["noise_sigma"] == pytest.approx(5e-4)
    assert p["occlusion_rate"] == 0.0
    raw = yaml.safe_load(vicon_params_path().read_text())
    for key, entry in raw.items():
        assert set(entry) == {"value", "unit", "source"}, key
        assert entry["unit"] in {"cm", "mm", "m", "deg", "rad", "Hz", "s", "-"}, key


def test_vicon_yaml_bad_unit_is_param_error(tmp_path):
    f = tmp_path / "vicon.yaml"
    f.write_text("g1: {value: [0, 1, 2], unit: furlong, source: x}\n")
    with pytest.raises(ParamError, match="furlong"):
        load_vicon_defaults(f)


def test_identity_attitude_matches_layout():
    lay = MarkerLayout.default()
    pos_I = np.array([1.0, 2.0, -0.5])  # paper frame, 0.5 m up
    m = marker_positions_world(pos_I, np.eye(3), CG_F, 0.0, lay)
    assert m.shape == (6, 3)
    # F sits at pos_cg - cg_F (identity attitude); marker = F + marker_F, then to world
    F_I = pos_I - CG_F
    for name in ("g1", "g2", "g3", "g6"):
        np.testing.assert_allclose(m[lay.index(name)], fr.paper_to_world(F_I + lay.position_F(name)), atol=1e-15)
    np.testing.assert_allclose(m[lay.index("g4")], fr.paper_to_world(F_I + [0.02, 0.0, 0.14]), atol=1e-15)
    np.testing.assert_allclose(m[lay.index("g5")], fr.paper_to_world(F_I + [-0.02, 0.0, 0.14]), atol=1e-15)
    # world Z of the base markers: altitude of the base, below the cage-top g6
    assert m[lay.index("g6"), 2] > m[lay.index("g1"), 2]


def test_rotor_markers_antipodal_and_turn_positively_about_K_B():
    lay = MarkerLayout.default()
    a = np.linspace(0, 2 * np.pi, 9)
    b = markers_body_F(lay, a)
    i4, i5 = lay.index("g4"), lay.index("g5")
    np.testing.assert_allclose(b[:, i4, :2], -b[:, i5, :2], atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(b[:, i4, :2] - b[:, i5, :2], axis=-1), 0.04, atol=1e-15)
    # at a = 90 deg g4 points along +J_B (right): positive rotation about K_B (down)
    np.testing.assert_allclose(markers_body_F(lay, np.pi / 2)[i4], [0.0, 0.02, 0.14], atol=1e-15)
    # in world, with a random attitude, g4/g5 stay antipodal about the shaft axis
    T = fr.T_IB(np.array([0.4, -0.3, 2.0]))
    m = marker_positions_world(np.zeros(3), T, CG_F, 1.234, lay)
    shaft_W = fr.paper_to_world(T @ (np.array([0.0, 0.0, 0.14]) - CG_F))
    np.testing.assert_allclose(0.5 * (m[i4] + m[i5]), shaft_W, atol=1e-15)


def test_rigid_body_distances_preserved_under_random_attitude():
    lay = MarkerLayout.default()
    n = 100
    e = np.column_stack([RNG.uniform(-np.pi, np.pi, n), RNG.uniform(-1.5, 1.5, n), RNG.uniform(-np.pi, np.pi, n)])
    pos = RNG.normal(size=(n, 3))
    phase = RNG.uniform(0, 2 * np.pi, n)
    m = marker_positions_world_batch(pos, fr.T_IB(e), CG_F, phase, lay)
    assert m.shape == (n, 6, 3)
    body = markers_body_F(lay, phase)
    dw = np.linalg.norm(m[:, :, None, :] - m[:, None, :, :], axis=-1)
    db = np.linalg.norm(body[:, :, None, :] - body[:, None, :, :], axis=-1)
    np.testing.assert_allclose(dw, db, atol=1e-12)
    # handedness preserved as well (a rotation, not a reflection)
    i1, i2, i3 = (lay.index(k) for k in ("g1", "g2", "g3"))
    vol_w = np.einsum("ni,ni->n", np.cross(m[:, i2] - m[:, i1], m[:, i3] - m[:, i1]), m[:, lay.index("g6")] - m[:, i1])
    vol_b = np.einsum(
        "ni,ni->n",
        np.cross(body[:, i2] - body[:, i1], body[:, i3] - body[:, i1]),
        body[:, lay.index("g6")] - body[:, i1],
    )
    # D = diag(1, -1, -1) has det +1, so world and body volumes agree in sign
    np.testing.assert_allclose(vol_w, vol_b, atol=1e-12)
    # single-sample and batch agree
    np.testing.assert_allclose(marker_positions_world(pos[3], fr.T_IB(e[3]), CG_F, phase[3], lay), m[3], atol=1e-15)


def test_noise_statistics_and_occlusion():
    m = np.zeros((20000, 6, 3))
    noisy = add_vicon_noise(m, 5e-4, 0.0, np.random.default_rng(0))
    assert np.std(noisy) == pytest.approx(5e-4, rel=0.02)
    assert np.all(m == 0)  # input untouched
    occ = add_vicon_noise(m, 0.0, 0.1, 1)
    nan = np.isnan(occ)
    assert np.all(nan.all(axis=-1) == nan.any(axis=-1))  # whole markers only
    assert nan.all(axis=-1).mean() == pytest.approx(0.1, abs=0.01)
    assert np.all(occ[~nan] == 0)
    with pytest.raises(ValueError):
        add_vicon_noise(m, -1.0, 0.0, 0)
    with pytest.raises(ValueError):
        add_vicon_noise(m, 0.0, 1.5, 0)


def _trial_dict(**over):
    d = {
        "markers_cm": {"g1": [0.0, -6.0, 21.0], "g2": [6.0, 0.0, 21.0], "g3": [0.0, 6.0, 21.0], "g6": [0.0, 0.0, 0.5]},
        "rotor_markers": {"radius_cm": 2.0, "wl_cm": 14.0, "names": ["g4", "g5"]},
    }
    d.update(over)
    return d


def test_trial_dict_round_trip():
    lay = MarkerLayout.from_trial_dict(_trial_dict(), "t/trial.yaml")
    d2 = lay.to_trial_dict()
    assert d2 == _trial_dict()
    lay2 = MarkerLayout.from_trial_dict(d2, "x")
    np.testing.assert_allclose(lay2.base_F, MarkerLayout.default().base_F)
    assert lay2.names == MarkerLayout.default().names


@pytest.mark.parametrize(
    "d, match",
    [
        (_trial_dict(markers_cm={"g1": [0, -6, 21], "g2": [6, 0, 21]}), "missing g3"),
        (_trial_dict(markers_cm={"g1": [0, -6, 21], "g2": [0, 0, 21], "g3": [0, 6, 21]}), "collinear"),
        (_trial_dict(markers_cm={"g1": [0, 0, 21], "g2": [6, 0, 21], "g3": [0, 0, 21]}), "collinear"),
        (_trial_dict(markers_cm={"g1": [0, -6], "g2": [6, 0, 21], "g3": [0, 6, 21]}), "markers_cm.g1"),
        (_trial_dict(markers_cm={"g1": "a", "g2": [6, 0, 21], "g3": [0, 6, 21]}), "markers_cm.g1"),
        (_trial_dict(rotor_markers={"radius_cm": 2.0}), "rotor_markers.wl_cm"),
        (_trial_dict(rotor_markers={"radius_cm": 0.0, "wl_cm": 14.0}), "positive"),
        (_trial_dict(rotor_markers={"radius_cm": 2.0, "wl_cm": 14.0, "names": ["g4"]}), "2 distinct"),
        ({"rotor_markers": {"radius_cm": 2.0, "wl_cm": 14.0}}, "markers_cm"),
    ],
)
def test_bad_layouts_are_trial_errors(d, match):
    with pytest.raises(TrialError, match=match) as ei:
        MarkerLayout.from_trial_dict(d, "runs/a/trial.yaml")
    msg = str(ei.value)
    assert msg.startswith("runs/a/trial.yaml: ") and "\n" not in msg
