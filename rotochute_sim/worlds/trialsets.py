"""Standard trials made in a world, shared by the discovery tests, benchmarks and the demo.

    paths = standard_trials(MismatchWorld(effects={"climb_inflow": {}}), "/tmp/set")

A 1.2 m drop and three hops (different rotor speeds, pulse widths and internal-mass
directions), 19.5 s in all, as the Vicon records them (0.5 mm noise, 2 % occlusions).
Deterministic: trial i uses seed + i; a trial already in ``out_dir`` with the same key
(world stamp, its commands and start, noise, seed) is reused, not simulated again.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rotochute_sim.trials.format import write_trial
from rotochute_sim.worlds.mismatch import MismatchWorld, simulate_trial

__all__ = ["TrialSpec", "STANDARD", "VERTICAL_HOPS", "standard_trials"]


@dataclass(frozen=True)
class TrialSpec:
    """One standard trial: commands as sent (time s, rpm, deg), a start (None: at rest) and its length (s)."""

    name: str
    commands: tuple[tuple[float, float, float], ...]
    duration: float
    init: tuple[tuple[str, float], ...] | None = None  # (key, SI value) pairs of an initial condition

    def init_dict(self) -> dict[str, float] | None:
        """The start as a dict (m, rad), or None for at rest on the cushion."""
        return dict(self.init) if self.init is not None else None


def _hop(rpm: float, psi_deg: float, width: float, duration: float) -> TrialSpec:
    return TrialSpec(
        f"hop-{rpm:.0f}rpm-psi{psi_deg:+.0f}",
        ((0.0, 0.0, psi_deg), (0.3, rpm, psi_deg), (0.3 + width, 0.0, psi_deg)),
        duration,
    )


#: the drop of the paper's contact validation and three hops about its flight test and Fig. 20
STANDARD: tuple[TrialSpec, ...] = (
    TrialSpec(
        "drop-1.2m",
        ((0.0, 0.0, 180.0),),
        3.0,
        (("altitude", 1.2), ("roll", math.radians(1.5)), ("pitch", math.radians(-1.0))),
    ),
    _hop(2540.0, 180.0, 1.0, 5.0),
    _hop(2800.0, 0.0, 0.8, 5.5),
    _hop(3200.0, -90.0, 1.0, 6.0),
)

#: two vertical hops (1 s at 2800 and 3200 rpm, the mass at 180 deg) to rest: a climb inflow and a steeper thrust
#: curve change such climbs almost alike (the tie rotochute plan is for; test/test_plan.py, bench/bench_plan.py)
VERTICAL_HOPS: tuple[TrialSpec, ...] = (
    TrialSpec("hop-2800rpm", ((0.0, 0.0, 180.0), (0.3, 2800.0, 180.0), (1.3, 0.0, 180.0)), 3.5),
    TrialSpec("hop-3200rpm", ((0.0, 0.0, 180.0), (0.3, 3200.0, 180.0), (1.3, 0.0, 180.0)), 3.5),
)


def _key(world: MismatchWorld, spec: TrialSpec, noise_mm: float, occlusion: float, seed: int) -> str:
    text = repr((world.stamp(), spec, float(noise_mm), float(occlusion), int(seed)))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _cached(path: Path, key: str) -> bool:
    try:
        meta = yaml.safe_load((path / "trial.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return False
    ok = isinstance(meta, dict) and (meta.get("trialset") or {}).get("key") == key
    return ok and (path / "markers.csv").is_file() and (path / "commands.csv").is_file()


def standard_trials(
    world: MismatchWorld | str | None,
    out_dir: str | Path,
    effects: Any = None,
    noise_mm: float = 0.5,
    occlusion: float = 0.02,
    seed: int = 0,
    specs: tuple[TrialSpec, ...] = STANDARD,
    reuse: bool = True,
) -> list[Path]:
    """Write the standard trials of ``world`` (a MismatchWorld, a "WORLD[:effects]" spec, or None: the base world
    with ``effects``) under out_dir; their paths."""
    if isinstance(world, str):
        world = MismatchWorld.from_spec(world, seed=seed)
    elif world is None:
        world = MismatchWorld(effects=effects, seed=seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, spec in enumerate(specs):
        path = out / spec.name
        key = _key(world, spec, noise_mm, occlusion, seed + i)
        if not (reuse and _cached(path, key)):
            trial = simulate_trial(
                [list(c) for c in spec.commands],
                init=spec.init_dict(),
                noise_mm=noise_mm,
                occlusion=occlusion,
                seed=seed + i,
                duration=spec.duration,
                name=spec.name,
                world=world,
            )
            trial.extra["trialset"] = {"key": key, "index": i}
            write_trial(trial, path)
        paths.append(path)
    return paths
