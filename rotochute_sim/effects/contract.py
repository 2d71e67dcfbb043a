"""The effect contract (docs/EFFECTS.md): a named extra load, switched on, off and fitted."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from rotochute_sim.errors import UserError


class EffectError(UserError):
    """An effect cannot be loaded or returned bad loads (names the effect and what is wrong)."""


def moves_motor(effect: Any) -> bool:
    """Whether an effect (instance or class) overrides Effect.motor_target_factor: it changes the rotor speed."""
    cls = effect if isinstance(effect, type) else type(effect)
    hook = getattr(cls, "motor_target_factor", None)
    return hook is not None and hook is not Effect.motor_target_factor


class Effect:
    """Base class of a physical effect: override ``loads(s)``; declare ``params`` (SI defaults)."""

    name: ClassVar[str] = "effect"
    params: ClassVar[dict[str, float]] = {}
    states: ClassVar[dict[str, float]] = {}
    #: unit of each parameter (shown by diagnose, fit and calibrate), e.g. {"k": "s/m"}
    units: ClassVar[dict[str, str]] = {}
    #: a realistic size of each parameter for this vehicle: the scale of a fit, and the size tests hide
    typical: ClassVar[dict[str, float]] = {}
    #: True if it changes nothing while the rotor stands still and is commanded to (its loads, state derivatives
    #: and motor factor act through the rotor speed or thrust alone): a model's rest pose on the cushion is then
    #: the same with it as without (run.settled_state settles once for both). The safe default: False.
    rotor_driven: ClassVar[bool] = False
    #: optional: a short equation and reference, shown by diagnose/fit
    equation: ClassVar[str] = ""
    reference: ClassVar[str] = ""

    def __init__(self, **overrides: float) -> None:
        unknown = set(overrides) - set(self.params)
        if unknown:
            raise EffectError(
                f"effect '{self.name}' has no parameter(s) {sorted(unknown)} (has: {sorted(self.params)})"
            )
        self.p: dict[str, float] = {k: float(v) for k, v in self.params.items()}
        for k, v in overrides.items():
            try:
                self.p[k] = float(v)
            except (TypeError, ValueError):
                raise EffectError(f"effect '{self.name}': parameter '{k}' must be a number, got {v!r}") from None

    def loads(self, s: Any) -> tuple[np.ndarray, np.ndarray]:
        """Extra force (N) and moment about the mass center (N m), body axes B."""
        raise NotImplementedError

    def motor_target_factor(self, s: Any) -> float:
        """Optional: the share (>= 0) of the commanded rotor speed the motor drives toward now (1: unchanged).

        An effect on the motor rather than on the loads (a sagging supply) overrides it; the
        model's own laws then give thrust, current and the rotor's torques at the speed reached.
        """
        return 1.0

    def derivatives(self, s: Any, x: np.ndarray) -> np.ndarray:
        """Time derivative of this effect's own states (declared in ``states``)."""
        return np.zeros(len(self.states))

    def __repr__(self) -> str:
        pars = ", ".join(f"{k}={v:.4g}" for k, v in self.p.items())
        return f"{self.name}({pars})"
