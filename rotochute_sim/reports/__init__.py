"""Reports a person reads in a browser: one self-contained HTML page per command and a story page linking them.

    write_compare_report(comparison, DIR)   compare --report DIR
    write_diagnose_report(diagnosis, DIR)   diagnose --report DIR
    write_fit_report(fit_result, DIR)       fit --report DIR
    write_calibrate_report(result, DIR)     calibrate --report DIR
    write_plan_report(plan_doc, DIR)        plan --report DIR
    write_story(DIR, compare_before=..., compare_after=..., diagnose=..., fit=...)

Each writes DIR/index.html (plotly.js inline: readable offline from the file alone), the
figures a paper wants as PNG and SVG beside it, and DIR/view.json.gz for the story page.
Layout: fmt (one number format), display (continuous attitude, debounced phases), views
(plain data), adapters (result -> view), figures (plotly + matplotlib), page (HTML), pages.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = [
    "write_compare_report",
    "write_diagnose_report",
    "write_fit_report",
    "write_calibrate_report",
    "write_plan_report",
    "write_story",
]


def write_compare_report(comparison: Any, directory: str | Path, label: str = "model") -> Path:
    """The compare page of a compare.Comparison in directory; returns index.html's path."""
    from rotochute_sim.reports import adapters, pages

    return pages.compare_page(adapters.comparison_view(comparison, label), directory)


def write_diagnose_report(diagnosis: Any, directory: str | Path) -> Path:
    """The diagnose page of a diagnose.Diagnosis in directory; returns index.html's path."""
    from rotochute_sim.reports import adapters, pages

    return pages.diagnose_page(adapters.diagnosis_view(diagnosis), directory)


def write_fit_report(result: Any, directory: str | Path) -> Path:
    """The fit page of a fit.FitResult in directory; returns index.html's path."""
    from rotochute_sim.reports import adapters, pages

    return pages.fit_page(adapters.fit_view(result), directory)


def write_calibrate_report(result: Any, directory: str | Path) -> Path:
    """The calibrate page of a calibration result (the fit result's fields) in directory; returns index.html's path."""
    from rotochute_sim.reports import adapters, pages

    return pages.calibrate_page(adapters.calibration_view(result), directory)


def write_plan_report(doc: Any, directory: str | Path) -> Path:
    """The plan page of a plan's JSON document ({"trials": [...]}) in directory; returns index.html's path."""
    from rotochute_sim.reports import adapters, pages

    for meth in ("to_dict", "to_json"):
        if hasattr(doc, meth):
            doc = getattr(doc, meth)()
            break
    return pages.plan_page(adapters.plan_view(doc), directory)


def write_story(directory: str | Path, **parts: Any) -> Path:
    """The story page in directory from the command pages' folders (compare_before, compare_after, diagnose, fit, calibrate, plan)."""
    from rotochute_sim.reports import pages

    return pages.story_page(directory, **parts)
