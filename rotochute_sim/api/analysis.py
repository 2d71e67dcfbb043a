"""``compare``, ``diagnose``, ``fit``, ``calibrate``, ``plan``: the model against measured trials, the engine the
commands use.

Each returns the engine's own result object (Comparison, Diagnosis, FitResult, Calibration, PlanResult) with
``summary()`` (the command's text), ``to_dict()`` (its ``--json``), ``to_dataframe()`` and
``plot()``. Trials are Trial objects or paths (loaded with :func:`load_trial`); progress
goes to stderr only with ``progress=True``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from rotochute_sim.analysis.replay import DEFAULT_RESTART
from rotochute_sim.api.trials import TrialLike, as_trials
from rotochute_sim.model.vehicle import Model

if TYPE_CHECKING:  # pragma: no cover
    from rotochute_sim.analysis.calibrate import Calibration
    from rotochute_sim.analysis.compare import Comparison
    from rotochute_sim.analysis.diagnose import Diagnosis
    from rotochute_sim.analysis.fit import FitResult
    from rotochute_sim.analysis.plan.planner import PlanResult

__all__ = ["compare", "diagnose", "fit", "calibrate", "plan"]


def compare(
    model: Model,
    trials: TrialLike | Sequence[TrialLike],
    restart: str = DEFAULT_RESTART["compare"],
    progress: bool = False,
) -> Comparison:
    """The model replayed through the trials (``restart``: none, hops, landings) and its errors per channel and phase
    (position mm, attitude deg, velocities m/s, rates deg/s, rotor rpm), as ``rotochute compare``."""
    from rotochute_sim.analysis.compare import compare_trials

    return compare_trials(as_trials(trials), model, progress=progress, restart=restart)


def diagnose(
    model: Model,
    trials: TrialLike | Sequence[TrialLike],
    candidates: Sequence[str] = (),
    params: bool = True,
    restart: str = DEFAULT_RESTART["diagnose"],
    progress: bool = False,
    folds: str = "trials",
    calibration: Sequence[str | Path] = (),
    prior: str = "auto",
) -> Diagnosis:
    """Where the model fails and which effect (library, ``candidates`` "file.py:Class", or with ``params`` a wrong
    constant of the model) explains the residual loads, as ``rotochute diagnose``; ``.best`` names it (or None).
    ``folds="hops"`` holds out each hop of the trials in turn instead of each trial (one recording of several hops).
    ``calibration``: overlays with a ``covariance:`` section (``calibrate``'s): the constants the explanation moves
    beyond 3 of their calibrated 1-sigma are named (``.beyond_calibration``, the verdict), and with ``prior``
    "auto" (a calibration on other trials), or "on", the search's fits are held to them (``.prior``; "off": not)."""
    from rotochute_sim.analysis.diagnose import diagnose as _diagnose
    from rotochute_sim.analysis.discovery.prior import calibration_prior
    from rotochute_sim.model.params import covariance_sigmas

    tt = as_trials(trials)
    return _diagnose(
        tt,
        model,
        list(candidates),
        with_params=params,
        quiet=not progress,
        restart=restart,
        folds=folds,
        calibrated=covariance_sigmas(calibration),
        prior=calibration_prior(calibration, tt, prior),
    )


def fit(
    model: Model,
    trials: TrialLike | Sequence[TrialLike],
    effect: str | Sequence[str] | None = None,
    free: Sequence[str] = (),
    restart: str = DEFAULT_RESTART["fit"],
    max_iter: int = 8,
    start: Mapping[str, float] | None = None,
    progress: bool = False,
    calibration: Sequence[str | Path] = (),
    prior: str = "auto",
) -> FitResult:
    """Add ``effect`` (library name, "file.py:Class", or a parameter name; or a list of them, fitted jointly, their
    parameters named ``NAME.param``) and/or free the parameters ``free`` (``section.key[i]``), fit them to the
    trials by least squares on the output error, as ``rotochute fit``.

    ``.params`` are the fitted values (SI), ``.reduction`` the share of position error removed,
    ``.model`` the fitted model (for compare, simulate, or ``.write_overlay(path)`` for the nodes).
    ``calibration``, ``prior``: as diagnose's: a freed constant a calibration on other trials gave a 1-sigma is held
    to it (``.prior`` says what was taken).
    """
    from rotochute_sim.analysis.discovery.prior import calibration_prior
    from rotochute_sim.analysis.fit import fit as _fit

    tt = as_trials(trials)
    return _fit(
        tt,
        model,
        effect,
        list(free),
        max_iter=max_iter,
        start=dict(start) if start else None,
        quiet=not progress,
        restart=restart,
        prior=calibration_prior(calibration, tt, prior),
    )


def calibrate(
    model: Model,
    trials: TrialLike | Sequence[TrialLike],
    free: Sequence[str] | None = None,
    restart: str = DEFAULT_RESTART["fit"],
    max_iter: int = 12,
    progress: bool = False,
) -> Calibration:
    """Fit the model's uncertain constants ``free`` (default analysis.calibrate.DEFAULT_FREE: thrust, motor, drag
    and CP, contact, the mass centre across the shaft) jointly to the trials within their params/ ranges, as
    ``rotochute calibrate``.

    ``.values`` and ``.sigma`` are SI; ``.combinations`` says what the trials identify;
    ``.model`` is the calibrated model and ``.write_overlay(path)`` its overlay (``--params``).
    """
    from rotochute_sim.analysis.calibrate import DEFAULT_FREE
    from rotochute_sim.analysis.calibrate import calibrate as _calibrate

    names = list(DEFAULT_FREE if free is None else free)
    return _calibrate(as_trials(trials), model, names, restart=restart, max_nfev=max_iter, quiet=not progress)


def plan(
    model: Model,
    trials: TrialLike | Sequence[TrialLike],
    between: Sequence[str] | None = None,
    identify: Sequence[str] | None = None,
    budget: int = 5,
    room: str | None = None,
    kinds: Sequence[str] = ("hop", "two_step", "drop"),
    progress: bool = False,
) -> PlanResult:
    """What to fly next, as ``rotochute plan``: the menu's flights that best tell ``between``'s two explanations
    apart (effects or section.key constants, each fitted to the trials first) or most shrink the joint interval of
    ``identify``'s parameters (section.key, or effect.param such as "hardening_cushion.k3"), best first; with
    neither, what a diagnosis leaves confounded or a calibration correlated. ``room`` "LxWxH" in m.

    ``.ranked[0].flight.write_commands(path)`` writes the best flight's commands.csv; ``write_plan(result, dir)``
    (analysis.plan.planner) the command's files.
    """
    from rotochute_sim.analysis.plan.run import plan as _plan

    return _plan(as_trials(trials), model, between, identify, budget, room, kinds, progress=progress)
