"""A calibration as prior knowledge: what earlier trials said of the model's constants, held in the search's fits.

``calibrate`` (and ``fit --out``) write each constant's covariance with the fingerprints of the trials it was fitted on
(``covariance: trials:``, Trial.fingerprint). When ``diagnose`` then explains other trials, that calibration is
evidence the new trials do not carry: the search's fits weigh each calibrated constant's move against its 1-sigma as
one more measurement (optimize.Problem.prior_rows; Gaussian, each constant on its own: the marginal sigmas, looser
than the joint covariance), so a constant the calibration pinned moves only as far as the new trials insist. On the
third build with a hidden shaft tilt, the fits without it moved the mass centre by 21 of its calibrated sigma and
took the tilt three times too large; held to the calibration they took it at 0.015, -0.012 rad (0.02, -0.015 hidden).

On the trials the calibration was fitted on, the same evidence would count twice, and a calibration that took up part
of a missing effect would keep the search from undoing it: ``auto`` (the default) takes as prior only the overlays
that name their trials, most of them not among these (a drop without rotor is the same recording with an effect of
the rotor hidden or not: shared, it counts twice, and the others still bring what these trials lack).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rotochute_sim.analysis.residuals import DiagnoseError
from rotochute_sim.model.params import covariance_sigmas, covariance_trials

#: how diagnose takes a calibration's covariance: as prior where it came from other trials, always, or never
MODES = ("auto", "on", "off")


@dataclass
class Prior:
    """The calibrated 1-sigma (SI, by constant) the search's fits are held to, and what was decided and why."""

    sigmas: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The --json block: the constants held and the reasons per overlay."""
        return {"constants": sorted(self.sigmas), "notes": self.notes}


def calibration_prior(paths: Sequence[str | Path | Any], trials: Sequence[Any], mode: str = "auto") -> Prior:
    """The prior the overlays' ``covariance:`` sections give a diagnosis of ``trials`` (Trial objects) under
    ``mode`` (MODES): each overlay's sigmas join when mode is "on", or "auto" and the overlay names the trials it was
    fitted on and fewer than half of them are among these."""
    if mode not in MODES:
        raise DiagnoseError(f"prior must be one of {', '.join(MODES)}, got {mode!r}")
    out = Prior()
    here = {tr.fingerprint() for tr in trials}
    for path in paths:
        sig = covariance_sigmas([path])
        if not sig:  # no covariance section (an overlay given as a mapping carries none)
            continue
        own = covariance_trials(path)
        name = Path(path).name
        if mode == "off":
            out.notes.append(f"{name}: not taken as prior (prior off)")
            continue
        if mode == "auto" and own is None:
            out.notes.append(f"{name}: not taken as prior: it does not name the trials it was fitted on")
            continue
        own = set(own or ())
        shared = len(here & own)
        if mode == "auto" and 2 * shared >= len(own):
            out.notes.append(
                f"{name}: not taken as prior: {shared} of the {len(own)} trial(s) it was fitted on are among these "
                "(its evidence would count twice)"
            )
            continue
        # the model's constants only: an effect's fitted parameters (``effects.NAME.param``, from fit --out) are
        # the search's own candidates, refitted freely
        consts = {k: v for k, v in sig.items() if not k.startswith("effects.")}
        out.sigmas.update(consts)
        also = f" ({shared} of its {len(own)} trial(s) among these: theirs counts twice)" if shared else ""
        out.notes.append(f"{name}: {len(consts)} constant(s) held to their calibrated 1-sigma{also}")
    return out
