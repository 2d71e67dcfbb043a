"""Parameters: every number of the model, read from params/*.yaml and converted to SI here only.

Each YAML file is one *section* (its stem); each entry is
``key: {value: <number or list>, unit: "<unit>", source: "<where it came from>"}``, and an
uncertain constant may carry ``range: [lo, hi]`` (same unit) with ``range_reason: "<why>"``:
the plausible interval a calibration (``rotochute calibrate``, ``diagnose``) may move it in; a
vector may carry one ``[lo, hi]`` for all its components or a list of them, one per component.
The shipped files define the schema: a user's file or overlay with an unknown key, a
missing key, a unit that is not known, or a physically impossible value stops with a
ParamError naming the key and the file.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rotochute_sim.errors import ParamError

#: libyaml's parser where PyYAML has it (10x the pure-Python one: every command and model build reads 12 files), same safe constructor
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

RPM = 2.0 * math.pi / 60.0
DEG = math.pi / 180.0

#: unit string -> factor to SI. The only place a unit is converted.
UNITS: dict[str, float] = {
    "-": 1.0,
    "kg": 1.0,
    "g": 1e-3,
    "m": 1.0,
    "cm": 1e-2,
    "mm": 1e-3,
    "cm^2": 1e-4,
    "m^2": 1.0,
    "g*cm^2": 1e-7,
    "kg*m^2": 1.0,
    "s": 1.0,
    "ms": 1e-3,
    "Hz": 1.0,
    "rad": 1.0,
    "deg": DEG,
    "rad/s": 1.0,
    "rpm": RPM,
    "deg/s": DEG,
    "m/s": 1.0,
    "m/s^2": 1.0,
    "kg/m^3": 1.0,
    "N": 1.0,
    "N/m": 1.0,
    "N*s/m": 1.0,
    "N*m": 1.0,
    "N/m^3": 1.0,
    "N/rpm": 1.0 / RPM,
    "N/rpm^2": 1.0 / RPM**2,
    "A": 1.0,
    "A/rpm": 1.0 / RPM,
    "A/rpm^2": 1.0 / RPM**2,
    "V": 1.0,
    "W": 1.0,
    "mAh": 3.6,
    "C": 1.0,
    "ohm": 1.0,
    "1/s": 1.0,
    "s/m": 1.0,
    "N*m/rpm^2": 1.0 / RPM**2,
    "rpm/s": RPM,
    "mm/s": 1e-3,
    "N*s^2/m": 1.0,
    "N*m*s^2": 1.0,
    "s^2/rad": 1.0,
}

#: keys the model reads, by section: a parameter folder lacking one stops with the key and file named.
REQUIRED: dict[str, tuple[str, ...]] = {
    "vehicle": (
        "P_F",
        "cd_powered",
        "cd_unpowered",
        "cg_F",
        "cp_lateral_F",
        "cp_wl_powered",
        "cp_wl_unpowered",
        "damping_coeffs",
        "inertia_diag",
        "inertia_products",
        "internal_mass",
        "internal_mass_d_ref",
        "internal_mass_psi_ref",
        "mass",
        "ref_area",
        "ref_diameter",
        "rotor_hub_F",
        "rotor_lag_tau",
        "rotor_lag_inertial",
        "rotor_radius",
    ),
    "contact": ("c1n", "c1t", "c2n", "c2t", "k1n", "k1t", "k2n", "k2t", "mu"),
    "hull": (
        "cage_radius",
        "cage_rings",
        "cage_vertices_per_ring",
        "cushion_bottom_wl",
        "cushion_radius",
        "cushion_flat_radius",
        "cushion_rim_radius",
        "cushion_vertices",
        "use_cage",
        "vertex_spacing",
    ),
    "rotor": (
        "battery_capacity",
        "battery_voltage",
        "current_0",
        "current_lin",
        "current_quad",
        "ge_min_height_ratio",
        "ge_strength",
        "motor_inv_accel",
        "motor_tau_down",
        "motor_tau_up",
        "servo_rate",
        "servo_tau",
        "servo_travel",
        "thrust_lin",
        "thrust_quad",
    ),
    "environment": ("air_density", "gravity"),
    "integrator": ("dt", "max_rate", "max_speed", "settle_time"),
}

#: physical checks: key -> rule. Applied after conversion.
CHECKS: dict[str, str] = {
    "vehicle.mass": "positive",
    "vehicle.internal_mass": "nonnegative",
    "vehicle.ref_diameter": "positive",
    "vehicle.ref_area": "positive",
    "vehicle.rotor_lag_tau": "positive",
    "vehicle.rotor_lag_inertial": "unit interval",
    "vehicle.rotor_radius": "positive",
    "vehicle.cd_powered": "nonnegative",
    "vehicle.cd_unpowered": "nonnegative",
    "vehicle.inertia_diag": "positive",
    "contact.k1n": "nonnegative",
    "contact.k1t": "nonnegative",
    "contact.k2n": "nonnegative",
    "contact.k2t": "nonnegative",
    "contact.c1n": "positive",
    "contact.c1t": "positive",
    "contact.c2n": "positive",
    "contact.c2t": "positive",
    "contact.mu": "nonnegative",
    "hull.cushion_vertices": "positive",
    "hull.vertex_spacing": "positive",
    "hull.cage_radius": "positive",
    "hull.cushion_radius": "positive",
    "hull.cushion_flat_radius": "nonnegative",
    "hull.cushion_rim_radius": "nonnegative",
    "environment.gravity": "positive",
    "environment.air_density": "nonnegative",
    "integrator.dt": "positive",
    "rotor.motor_tau_up": "positive",
    "rotor.motor_tau_down": "positive",
    "rotor.motor_inv_accel": "nonnegative",
    "rotor.battery_capacity": "positive",
    "rotor.battery_voltage": "positive",
    "rotor.servo_rate": "positive",
    "rotor.servo_tau": "positive",
    "rotor.ge_strength": "nonnegative",
    "rotor.ge_min_height_ratio": "positive",
}


def params_dir() -> Path:
    """Folder of the shipped parameter files: the source tree's params/, else the installed package's share/ copy."""
    tree = Path(__file__).resolve().parents[2]
    here = tree / "params"
    if here.is_dir() and (tree / "package.xml").is_file():  # running from a source checkout
        return here
    looked = [str(here)]
    try:  # installed (colcon / ament_python): the package's share directory in the ament index
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            shared = Path(get_package_share_directory("rotochute_sim")) / "params"
            if shared.is_dir():
                return shared
            looked.append(str(shared))
        except (PackageNotFoundError, ValueError):
            looked.append("the ament index (package rotochute_sim not registered)")
    except ImportError:
        pass
    installed = Path(sys.prefix) / "share" / "rotochute_sim" / "params"  # pip install without ament
    if installed.is_dir():
        return installed
    looked.append(str(installed))
    raise ParamError(f"parameter folder not found (looked in {', '.join(looked)})")


@dataclass
class Entry:
    """One parameter: SI value, the unit it was written in, its source and file."""

    value: Any
    unit: str
    source: str
    file: str
    #: plausible interval, SI (params/*.yaml ``range``); of a vector, one for all components or one per component
    range: tuple[float, float] | tuple[tuple[float, float], ...] | None = None
    range_reason: str = ""


@dataclass
class Params:
    """All parameters, SI, by section and key: ``P["vehicle"]["mass"]`` or ``P.get("vehicle.mass")``."""

    entries: dict[str, dict[str, Entry]]
    effects: dict[str, dict[str, float]] = field(default_factory=dict)

    def __getitem__(self, section: str) -> dict[str, Any]:
        try:
            return {k: e.value for k, e in self.entries[section].items()}
        except KeyError:
            raise ParamError(f"no parameter section '{section}' (have: {', '.join(sorted(self.entries))})") from None

    def get(self, dotted: str) -> Any:
        """SI value of ``section.key``."""
        return self.entry(dotted).value

    def entry(self, dotted: str) -> Entry:
        """The full entry (value, unit, source, file) of ``section.key``."""
        section, _, key = dotted.partition(".")
        try:
            return self.entries[section][key]
        except KeyError:
            raise ParamError(f"unknown parameter '{dotted}'") from None

    def keys(self) -> list[str]:
        """Every ``section.key``."""
        return [f"{s}.{k}" for s, d in self.entries.items() for k in d]

    def copy(self) -> Params:
        """A deep copy that can be changed without touching this one."""
        # by hand, not copy.deepcopy: a fit copies the parameters for every Jacobian column
        # (serial work beside the parallel runs), and deepcopy of the whole took twice as long
        return Params(
            {
                s: {k: dataclasses.replace(e, value=copy.deepcopy(e.value)) for k, e in d.items()}
                for s, d in self.entries.items()
            },
            copy.deepcopy(self.effects),
        )

    def set(self, dotted: str, value: Any, unit: str | None = None, where: str = "--set") -> None:
        """Set ``section.key`` from a value in ``unit`` (default: the unit its file uses)."""
        old = self.entry(dotted)
        unit = old.unit if unit is None else unit
        si = _to_si(value, unit, dotted, where)
        if np.shape(si) != np.shape(old.value):
            raise ParamError(
                f"{where}: '{dotted}' needs shape {np.shape(old.value) or 'scalar'}, got {np.shape(si) or 'scalar'}"
            )
        _check(dotted, si, where)
        self.entries[dotted.split(".")[0]][dotted.split(".", 1)[1]] = Entry(
            si, unit, f"set by {where}", where, old.range, old.range_reason
        )
        if dotted.startswith("vehicle."):
            check_mass_properties(self, where)

    def display(self, dotted: str) -> Any:
        """Value of ``section.key`` in the unit its file uses (for reports)."""
        e = self.entry(dotted)
        return np.asarray(e.value) / UNITS[e.unit] if not np.isscalar(e.value) else e.value / UNITS[e.unit]


def split_key(key: str) -> tuple[str, int | None]:
    """``section.key[i]`` -> (``section.key``, i); ``section.key`` -> (``section.key``, None)."""
    if key.endswith("]") and "[" in key:
        base, _, idx = key[:-1].partition("[")
        try:
            return base, int(idx)
        except ValueError:
            raise ParamError(f"parameter '{key}': the index must be a whole number") from None
    return key, None


def get_param(P: Params, key: str) -> float:
    """SI value of ``section.key`` or of component i of ``section.key[i]`` (a vector needs an index)."""
    base, i = split_key(key)
    v = P.get(base)
    if i is None:
        if not np.isscalar(v):
            raise ParamError(f"parameter '{key}' is a vector; name a component, e.g. '{key}[0]'")
        return float(v)
    arr = np.asarray(v, dtype=float)
    if not 0 <= i < arr.size:
        raise ParamError(f"parameter '{key}': index out of range (size {arr.size})")
    return float(arr[i])


def range_of(P: Params, key: str) -> tuple[float, float] | None:
    """The plausible interval (SI) of ``section.key`` or of component i of ``section.key[i]`` (params/ ``range``), None
    where params/ gives none."""
    base, i = split_key(key)
    rng = P.entry(base).range
    if rng is None or not isinstance(rng[0], tuple):
        return rng  # one interval for the value (or for every component of a vector)
    if i is None:
        raise ParamError(f"parameter '{key}' has a range per component; name a component, e.g. '{key}[0]'")
    get_param(P, key)  # index check
    return rng[i]


def warn_outside_range(P: Params, dotted: str, where: str) -> None:
    """Warn (UserWarning) where a value a user set is outside its plausible ``range`` in params/: the model runs with
    it, but a typo in a unit (kg for g) shows here, and calibrate and diagnose keep their fits within that range."""
    import warnings

    base, _ = split_key(dotted)
    e = P.entry(base)
    if e.range is None:
        return
    vals = np.atleast_1d(np.asarray(e.value, dtype=float))
    ranges = e.range if isinstance(e.range[0], tuple) else [e.range] * len(vals)
    for i, (v, (lo, hi)) in enumerate(zip(vals, ranges)):
        if not lo - 1e-12 * abs(lo) <= v <= hi + 1e-12 * abs(hi):
            name = base if np.ndim(e.value) == 0 else f"{base}[{i}]"
            warnings.warn(
                f"{where}: {name} = {in_unit(e.unit, v, digits=6)} is outside its plausible range "
                f"{in_unit(e.unit, lo, hi, digits=6)} ({e.range_reason or 'params/' + base.split('.')[0] + '.yaml'}); "
                "the model runs with it",
                stacklevel=2,
            )


def set_param(P: Params, key: str, value: float, where: str | None = None) -> None:
    """Set ``section.key`` or component i of ``section.key[i]`` to an SI value, in place (checked like --set)."""
    base, i = split_key(key)
    e = P.entry(base)
    where = where or f"fit {key}"
    if i is None:
        P.set(base, float(value) / UNITS[e.unit], where=where)
    else:
        arr = np.array(e.value, dtype=float)
        get_param(P, key)  # index check
        arr[i] = value
        P.set(base, (arr / UNITS[e.unit]).tolist(), where=where)


def set_in_file_unit(P: Params, key: str, value: float | Sequence[float], where: str) -> None:
    """Set ``section.key`` (a number or a whole vector) or component i of ``section.key[i]`` to a value in the unit
    its file uses, in place (as --set)."""
    base, i = split_key(key)
    if i is None:
        P.set(base, value, where=where)
        return
    get_param(P, key)  # index check
    if not np.isscalar(value):
        raise ParamError(f"{where}: '{key}' is one component of a vector: give one number, got {value!r}")
    arr = np.array(P.display(base), dtype=float)
    arr[i] = float(value)
    P.set(base, arr.tolist(), where=where)


def in_unit(unit: str, *si: float, digits: int = 4, sep: str = " to ") -> str:
    """SI values written in ``unit`` (UNITS; one it does not know: as they are) and named: ``"88 to 94 g"`` (``sep``
    between them); a ratio ("-") or no unit: the numbers alone."""
    f = UNITS.get(unit, 1.0)
    return sep.join(f"{x / f:.{digits}g}" for x in si) + (f" {unit}" if unit and unit != "-" else "")


def in_file_unit(P: Params, key: str, *si: float) -> str:
    """SI values of ``section.key[i]`` written in the unit its file uses (``"88 to 94 g"``); not a parameter (an
    effect's ``k``): as they are, SI."""
    try:
        unit = P.entry(split_key(key)[0]).unit
    except ParamError:
        unit = ""
    return in_unit(unit, *si)


def _to_si(value: Any, unit: str, key: str, where: str) -> Any:
    if unit not in UNITS:
        raise ParamError(f"{where}: '{key}' has unknown unit '{unit}' (known: {', '.join(sorted(UNITS))})")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParamError(f"{where}: '{key}' must be a number or a list of numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ParamError(f"{where}: '{key}' is not finite ({value!r})")
    arr = arr * UNITS[unit]
    return float(arr) if arr.ndim == 0 else arr


def _check(key: str, value: Any, where: str) -> None:
    rule = CHECKS.get(key)
    arr = np.asarray(value)
    if rule == "positive" and not np.all(arr > 0):
        raise ParamError(f"{where}: '{key}' must be positive, got {value}")
    if rule == "nonnegative" and not np.all(arr >= 0):
        raise ParamError(f"{where}: '{key}' must not be negative, got {value}")
    if rule == "unit interval" and not np.all((arr >= 0) & (arr <= 1)):
        raise ParamError(f"{where}: '{key}' must be within 0 to 1, got {value}")


def check_mass_properties(P: Params, where: str) -> None:
    """The inertia matrix about the mass center must be symmetric positive definite (and physical)."""
    d = np.asarray(P.get("vehicle.inertia_diag"))
    ixy, ixz, iyz = np.asarray(P.get("vehicle.inertia_products"))
    inertia = np.array([[d[0], ixy, ixz], [ixy, d[1], iyz], [ixz, iyz, d[2]]])
    ev = np.linalg.eigvalsh(inertia)
    if ev.min() <= 0:
        raise ParamError(
            f"{where}: 'vehicle.inertia_diag'/'vehicle.inertia_products' give an inertia matrix that is not positive definite (eigenvalues {ev})"
        )
    if ev.max() > ev.sum() - ev.max() + 1e-12:
        raise ParamError(
            f"{where}: the inertia matrix violates the triangle inequality (eigenvalues {ev}): not a physical body"
        )
    if P.get("vehicle.internal_mass") >= P.get("vehicle.mass"):
        unit = P.entry("vehicle.mass").unit
        raise ParamError(
            f"{where}: 'vehicle.internal_mass' ({in_unit(unit, P.get('vehicle.internal_mass'))}) must be less than "
            f"'vehicle.mass' ({in_unit(unit, P.get('vehicle.mass'))}; values without a unit are in their file's unit)"
        )


def _read_yaml(path: Path) -> Mapping[str, Any]:
    try:
        data = yaml.load(path.read_text(), Loader=_YAML_LOADER)
    except FileNotFoundError:
        raise ParamError(f"{path}: parameter file not found") from None
    except yaml.YAMLError as exc:
        raise ParamError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ParamError(f"{path}: expected a mapping of key: {{value, unit, source}}")
    return data


def _section_entries(path: Path, data: Mapping[str, Any]) -> dict[str, Entry]:
    out = {}
    for key, raw in data.items():
        dotted = f"{path.stem}.{key}"
        if not isinstance(raw, Mapping) or "value" not in raw or "unit" not in raw:
            raise ParamError(f"{path}: '{key}' must be {{value: ..., unit: ..., source: ...}}")
        extra = set(raw) - {"value", "unit", "source", "range", "range_reason"}
        if extra:
            raise ParamError(f"{path}: '{key}' has unknown field(s) {sorted(extra)}")
        si = _to_si(raw["value"], str(raw["unit"]), dotted, str(path))
        _check(dotted, si, str(path))
        rng = _range(raw.get("range"), str(raw["unit"]), si, dotted, str(path))
        out[key] = Entry(
            si, str(raw["unit"]), str(raw.get("source", "")), str(path), rng, str(raw.get("range_reason", ""))
        )
    return out


def _range(raw: Any, unit: str, si: Any, key: str, where: str) -> Any:
    """A ``range: [lo, hi]`` in the entry's unit, converted to SI; it must hold the value. A vector's may be a list of
    [lo, hi], one per component."""
    if raw is None:
        return None
    if isinstance(raw, Sequence) and raw and all(isinstance(r, Sequence) and not isinstance(r, str) for r in raw):
        n = np.size(si)
        if np.isscalar(si) or len(raw) != n:
            raise ParamError(f"{where}: '{key}': a range per component needs {n} [lo, hi] pairs, got {len(raw)}")
        return tuple(_range(r, unit, float(np.asarray(si)[i]), f"{key}[{i}]", where) for i, r in enumerate(raw))
    try:
        lo, hi = (float(v) * UNITS[unit] for v in raw)
    except (TypeError, ValueError):
        raise ParamError(f"{where}: '{key}': range must be [lo, hi] numbers, got {raw!r}") from None
    if not lo < hi:
        raise ParamError(f"{where}: '{key}': range [{lo}, {hi}] (SI) must have lo < hi")
    if not np.all((np.asarray(si) >= lo) & (np.asarray(si) <= hi)):
        raise ParamError(f"{where}: '{key}': value {si} lies outside its range [{lo:g}, {hi:g}] (SI)")
    return lo, hi


def load_section(path: str | Path) -> dict[str, Any]:
    """One parameter file alone, converted to SI: key -> float or array (same rules as load_params)."""
    path = Path(path)
    return {k: e.value for k, e in _section_entries(path, _read_yaml(path)).items()}


def load_params(
    overlays: Iterable[str | Path | Mapping[str, Any]] = (),
    sets: Iterable[str] = (),
    base_dir: str | Path | None = None,
) -> Params:
    """Load the shipped parameters, then apply overlay files/dicts and ``KEY=VALUE`` strings, in order."""
    base = Path(base_dir) if base_dir is not None else params_dir()
    files = sorted(base.glob("*.yaml"))
    if not files:
        raise ParamError(f"{base}: no parameter files (*.yaml) found")
    entries = {f.stem: _section_entries(f, _read_yaml(f)) for f in files}
    for section, keys in REQUIRED.items():
        path = base / f"{section}.yaml"
        if section not in entries:
            raise ParamError(f"{path}: parameter file missing (needed for {', '.join(keys[:3])}, ...)")
        missing = [k for k in keys if k not in entries[section]]
        if missing:
            raise ParamError(
                f"{path}: missing key '{missing[0]}'" + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
            )
    if base.resolve() != params_dir().resolve():  # a user's folder: the shipped files are the schema
        shipped = {f.stem: set(_read_yaml(f)) for f in params_dir().glob("*.yaml")}
        for section, d in entries.items():
            unknown = sorted(set(d) - shipped.get(section, set()))
            if section not in shipped or unknown:
                what = f"unknown key '{unknown[0]}'" if section in shipped else "unknown parameter file"
                raise ParamError(f"{base / (section + '.yaml')}: {what}")
    P = Params(entries)
    check_mass_properties(P, str(base / "vehicle.yaml"))
    for ov in overlays:
        apply_overlay(P, ov)
    for s in sets:
        key, eq, val = s.partition("=")
        if not eq:
            raise ParamError(f"--set '{s}': expected KEY=VALUE (e.g. contact.mu=2.5)")
        vals = [_num(v, s) for v in val.split(",")] if "," in val else _num(val, s)
        set_in_file_unit(P, key.strip(), vals, where=f"--set {s}")
        warn_outside_range(P, key.strip(), f"--set {s}")
    return P


def _num(text: str, where: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ParamError(f"{where}: '{text}' is not a number") from None


def apply_overlay(P: Params, overlay: str | Path | Mapping[str, Any]) -> None:
    """Apply an overlay: ``{section: {key: value | {value, unit}}, effects: {name: {param: value}}}``.

    A ``covariance:`` section (the fitted values' uncertainty, read by read_covariance) changes nothing.
    """
    where = str(overlay) if not isinstance(overlay, Mapping) else "overlay"
    data = _read_yaml(Path(overlay)) if not isinstance(overlay, Mapping) else overlay
    for section, block in data.items():
        if section == "covariance":
            continue
        if section == "effects":
            if not isinstance(block, Mapping):
                raise ParamError(f"{where}: 'effects' must map effect names to {{param: value}}")
            for name, pars in block.items():
                key = str(name)
                if ".py:" in key and not isinstance(overlay, Mapping):  # a user's effect file, relative to the overlay
                    file, _, cls = key.partition(".py:")
                    key = f"{(Path(overlay).parent / (file + '.py')).resolve()}:{cls}"
                P.effects[key] = {str(k): float(v) for k, v in (pars or {}).items()}
            continue
        if section not in P.entries:
            raise ParamError(
                f"{where}: unknown parameter section '{section}' (known: {', '.join(sorted(P.entries))}, effects)"
            )
        if not isinstance(block, Mapping):
            raise ParamError(f"{where}: section '{section}' must be a mapping of key: value")
        for key, raw in block.items():
            dotted = f"{section}.{key}"
            if key not in P.entries[section]:
                raise ParamError(f"{where}: unknown parameter '{dotted}'")
            if isinstance(raw, Mapping):
                P.set(dotted, raw.get("value"), unit=raw.get("unit"), where=where)
            else:
                P.set(dotted, raw, where=where)
            warn_outside_range(P, dotted, where)


def write_overlay(
    path: str | Path,
    values: Mapping[str, Any],
    effects: Mapping[str, Mapping[str, float]] | None = None,
    P: Params | None = None,
    comment: str = "",
    covariance: Mapping[str, Any] | None = None,
) -> None:
    """Write an overlay YAML: ``values`` are ``section.key`` -> SI value (written in the file's unit when P is given).

    ``covariance`` (``{"params": [names], "matrix": [[SI]]}``, names ``section.key[i]`` or
    ``effects.NAME.param``) is written as a ``covariance:`` section that apply_overlay ignores.
    """
    out: dict[str, Any] = {}
    values = _whole_vectors(values, P)
    for dotted, si in values.items():
        section, _, key = dotted.partition(".")
        unit = P.entry(dotted).unit if P is not None else None
        if unit is None:
            out.setdefault(section, {})[key] = np.asarray(si).tolist()
        else:
            val = (np.asarray(si) / UNITS[unit]).tolist()
            out.setdefault(section, {})[key] = {"value": val, "unit": unit}
    if effects:
        out["effects"] = {n: {k: float(v) for k, v in p.items()} for n, p in effects.items()}
    if covariance:
        names = [str(n) for n in covariance["params"]]
        mat = np.asarray(covariance["matrix"], dtype=float).reshape(len(names), len(names))
        out["covariance"] = {
            "unit": "SI",
            "source": str(covariance.get("source", "")),
            "params": names,
            "matrix": mat.tolist(),
        }
        if covariance.get("trials"):  # the fingerprints of the trials it was fitted on (Trial.fingerprint)
            out["covariance"]["trials"] = [str(t) for t in covariance["trials"]]
    text = (f"# {comment}\n" if comment else "") + yaml.safe_dump(out, sort_keys=False)
    Path(path).write_text(text)


def _whole_vectors(values: Mapping[str, Any], P: Params | None) -> dict[str, Any]:
    """``section.key[i]`` components folded into their whole vector (the other components as P has them)."""
    out: dict[str, Any] = {}
    for dotted, si in values.items():
        base, i = split_key(dotted)
        if i is None:
            out[base] = si
            continue
        if P is None:
            raise ParamError(f"overlay value '{dotted}': a vector component needs the parameters it belongs to")
        if base not in out:
            out[base] = np.array(P.get(base), dtype=float)
        get_param(P, dotted)  # index check
        out[base][i] = float(si)
    return out


def read_covariance(path: str | Path) -> tuple[list[str], np.ndarray] | None:
    """The ``covariance:`` section of an overlay: parameter names and their covariance matrix (SI), or None."""
    block = _read_yaml(Path(path)).get("covariance")
    if block is None:
        return None
    where = f"{path}: covariance"
    if not isinstance(block, Mapping) or "params" not in block or "matrix" not in block:
        raise ParamError(f"{where}: expected {{unit: SI, params: [names], matrix: [[...]]}}")
    if str(block.get("unit", "SI")) != "SI":
        raise ParamError(f"{where}: unit must be SI, got {block.get('unit')!r}")
    names = [str(n) for n in block["params"]]
    try:
        mat = np.asarray(block["matrix"], dtype=float)
    except (TypeError, ValueError):
        raise ParamError(f"{where}: matrix must be numbers") from None
    if mat.shape != (len(names), len(names)):
        raise ParamError(f"{where}: matrix must be {len(names)}x{len(names)} (one row per name), got {mat.shape}")
    if not np.all(np.isfinite(mat)) or not np.allclose(mat, mat.T, rtol=1e-9, atol=0.0):
        raise ParamError(f"{where}: matrix must be finite and symmetric")
    if np.linalg.eigvalsh(mat).min() < -1e-9 * max(float(np.abs(mat).max()), 1e-300):
        raise ParamError(f"{where}: matrix is not positive semi-definite")
    return names, mat


def covariance_trials(path: str | Path) -> list[str] | None:
    """The fingerprints (Trial.fingerprint) of the trials an overlay's ``covariance:`` was fitted on, or None where
    the overlay does not say (no covariance, or one written by hand or before overlays named them)."""
    block = _read_yaml(Path(path)).get("covariance")
    if not isinstance(block, Mapping) or block.get("trials") is None:
        return None
    got = block["trials"]
    if not isinstance(got, list) or not all(isinstance(t, str) for t in got):
        raise ParamError(f"{path}: covariance: trials must be a list of trial fingerprints (strings), got {got!r}")
    return list(got)


def overlays_covariance(paths: Sequence[str | Path | Mapping]) -> tuple[list[str], np.ndarray]:
    """The joint covariance (SI) of the overlays' ``covariance:`` sections (from ``calibrate``/``fit --out``):
    names (``section.key[i]``, ``effects.NAME.param``) and a block-diagonal matrix, overlays fitted separately taken
    as independent; a name two overlays give is an error; none: ([], 0x0)."""
    names: list[str] = []
    blocks: list[np.ndarray] = []
    for path in paths:
        if not isinstance(path, (str, Path)):
            continue  # an overlay given as a mapping carries no covariance section
        got = read_covariance(path)
        if got is None:
            continue
        dup = sorted(set(names) & set(got[0]))
        if dup:
            raise ParamError(f"{path}: covariance of {dup} is given by another overlay too")
        names += got[0]
        blocks.append(got[1])
    cov = np.zeros((len(names), len(names)))
    i = 0
    for b in blocks:
        cov[i : i + len(b), i : i + len(b)] = b
        i += len(b)
    return names, cov


def covariance_sigmas(paths: Sequence[str | Path | Mapping]) -> dict[str, float]:
    """1-sigma (SI) of each constant named in the overlays' ``covariance:`` sections, by name (overlays_covariance)."""
    names, cov = overlays_covariance(paths)
    return {n: float(math.sqrt(max(float(v), 0.0))) for n, v in zip(names, np.diag(cov))}
