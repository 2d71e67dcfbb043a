"""Parameter files: one SI conversion, and bad values stop with the key and the file named."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from rotochute_sim.errors import ParamError
from rotochute_sim.model.params import apply_overlay, load_params, params_dir, read_covariance, write_overlay


def test_table1_converts_to_si():
    P = load_params()
    assert P.get("vehicle.mass") == pytest.approx(0.0911)
    np.testing.assert_allclose(P.get("vehicle.cg_F"), [-0.0033, 0.0, 0.2])
    np.testing.assert_allclose(P.get("vehicle.inertia_diag"), [4011e-7, 4292e-7, 1013e-7])
    assert P.get("vehicle.ref_area") == pytest.approx(506.7e-4)
    assert P.get("vehicle.internal_mass_psi_ref") == pytest.approx(np.pi)
    assert P.get("integrator.dt") == pytest.approx(5e-4)
    assert P.display("vehicle.mass") == pytest.approx(91.1)


def _copy_params(tmp_path: Path) -> Path:
    d = tmp_path / "params"
    shutil.copytree(params_dir(), d)
    return d


def _edit(d: Path, name: str, old: str, new: str) -> Path:
    f = d / name
    text = f.read_text()
    assert old in text
    f.write_text(text.replace(old, new))
    return f


@pytest.mark.parametrize(
    "file,old,new,key",
    [
        ("vehicle.yaml", "mass: {value: 91.1,", "mass: {value: -1.0,", "vehicle.mass"),
        ("contact.yaml", "k1n: {value: 212.0,", "k1n: {value: -5.0,", "contact.k1n"),
        ("vehicle.yaml", "[0.0, 70.0, 0.0]", "[0.0, 9000.0, 0.0]", "not positive definite"),
        ("vehicle.yaml", 'unit: g, source: "Table 1"', 'unit: stone, source: "Table 1"', "unknown unit"),
        ("contact.yaml", "mu: {value", "mu_typo: {value", "missing key 'mu'"),
        ("contact.yaml", "mu: {value: 3.0,", "mu: {value: abc,", "contact.mu"),
    ],
)
def test_bad_parameter_files_name_key_and_file(tmp_path, file, old, new, key):
    d = _copy_params(tmp_path)
    path = _edit(d, file, old, new)
    with pytest.raises(ParamError) as err:
        load_params(base_dir=d)
    assert key in str(err.value)
    assert str(path) in str(err.value) or str(d) in str(err.value)


def test_unknown_key_in_a_users_folder(tmp_path):
    d = _copy_params(tmp_path)
    (d / "contact.yaml").write_text((d / "contact.yaml").read_text() + "mu_static: {value: 1, unit: '-'}\n")
    with pytest.raises(ParamError, match="unknown key 'mu_static'"):
        load_params(base_dir=d)


def test_overlays_and_sets(tmp_path):
    P = load_params(sets=["contact.mu=2.5", "vehicle.cg_F=-0.5,0,20"])
    assert P.get("contact.mu") == 2.5
    np.testing.assert_allclose(P.get("vehicle.cg_F"), [-0.005, 0, 0.2])
    with pytest.raises(ParamError, match="unknown parameter 'contact.nu'"):
        load_params(sets=["contact.nu=1"])
    with pytest.raises(ParamError, match="KEY=VALUE"):
        load_params(sets=["contact.mu"])
    with pytest.raises(ParamError, match="must be positive"):
        load_params(sets=["vehicle.mass=0"])
    ov = tmp_path / "ov.yaml"
    write_overlay(ov, {"vehicle.mass": 0.095, "rotor.motor_tau_up": 0.1}, effects={"climb_inflow": {"k": 0.2}}, P=P)
    Q = load_params([ov])
    assert Q.get("vehicle.mass") == pytest.approx(0.095)
    assert Q.entry("vehicle.mass").unit == "g"
    assert Q.effects == {"climb_inflow": {"k": 0.2}}
    # a covariance section (what fit writes for the sweep's Monte Carlo) is read back and ignored by the loader
    cov = {"params": ["vehicle.mass", "effects.climb_inflow.k"], "matrix": [[1e-8, 2e-7], [2e-7, 1e-4]]}
    write_overlay(ov, {"vehicle.mass": 0.095}, effects={"climb_inflow": {"k": 0.2}}, P=P, covariance=cov)
    assert load_params([ov]).get("vehicle.mass") == pytest.approx(0.095)
    names, mat = read_covariance(ov)
    assert names == cov["params"] and np.array_equal(mat, cov["matrix"])
    write_overlay(ov, {"vehicle.mass": 0.095}, P=P, covariance={"params": ["vehicle.mass"], "matrix": [[-1.0]]})
    with pytest.raises(ParamError, match="positive semi-definite"):
        read_covariance(ov)
    with pytest.raises(ParamError, match="unknown parameter section 'vehicel'"):
        apply_overlay(Q, {"vehicel": {"mass": 1}})
    with pytest.raises(ParamError, match="needs shape"):
        load_params(sets=["vehicle.cg_F=1"])


def test_overlay_of_a_vector_component_keeps_the_other_components(tmp_path):
    # fit --free vehicle.cg_F[1] writes the whole vector: the freed component, the others as the model has them
    from rotochute_sim.model.params import apply_overlay, load_params, write_overlay

    P = load_params()
    before = np.array(P.get("vehicle.cg_F"), dtype=float)
    path = tmp_path / "o.yaml"
    write_overlay(path, {"vehicle.cg_F[1]": 7.5e-4}, P=P)
    Q = load_params()
    apply_overlay(Q, path)
    after = np.array(Q.get("vehicle.cg_F"), dtype=float)
    np.testing.assert_allclose(after, [before[0], 7.5e-4, before[2]], rtol=1e-12, atol=1e-15)


def test_set_of_one_vector_component_in_the_files_unit():
    """--set vehicle.cg_F[1]=-0.6 sets that component (cm, as vehicle.yaml writes it) and keeps the others."""
    P0, P = load_params(), load_params(sets=["vehicle.cg_F[1]=-0.6"])
    assert P.get("vehicle.cg_F")[1] == pytest.approx(-0.006)
    np.testing.assert_array_equal(P.get("vehicle.cg_F")[[0, 2]], P0.get("vehicle.cg_F")[[0, 2]])
    with pytest.raises(ParamError, match=r"index out of range \(size 3\)"):
        load_params(sets=["vehicle.cg_F[3]=1"])
    with pytest.raises(ParamError, match="whole number"):
        load_params(sets=["vehicle.cg_F[x]=1"])
    with pytest.raises(ParamError, match="'a' is not a number"):
        load_params(sets=["vehicle.cg_F[0]=a"])
    with pytest.raises(ParamError, match="'b' is not a number"):
        load_params(sets=["vehicle.cg_F=1,b,2"])


def test_a_value_set_outside_its_plausible_range_is_warned_of_with_its_unit(tmp_path):
    """A mass written in kg where grams were meant (93 kg) is set as given, but warned of, the range in the same unit;
    a value inside its range, or a key without a range, sets quietly; a mass below the internal mass's names both."""
    import warnings

    from rotochute_sim.errors import ParamError

    ov = tmp_path / "o.yaml"
    ov.write_text("vehicle:\n  mass: {value: 93.0, unit: kg}\n")
    with pytest.warns(UserWarning, match=r"vehicle.mass = 93 kg is outside its plausible range 0.088 to 0.094 kg"):
        P = load_params([ov])
    assert P.get("vehicle.mass") == 93.0
    with pytest.warns(UserWarning, match=r"--set vehicle.cg_F=0,0,25: vehicle.cg_F\[2\] = 25 cm .* 19 to 21 cm"):
        load_params(sets=["vehicle.cg_F=0,0,25"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_params(sets=["vehicle.mass=92", "contact.mu=2.5"])  # inside their ranges
    with pytest.raises(
        ParamError, match=r"'vehicle.internal_mass' \(\d+ g\) must be less than 'vehicle.mass' \(0.094 g"
    ):
        load_params(sets=["vehicle.mass=0.094"])
