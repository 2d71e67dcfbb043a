"""Shim: the reports moved to rotochute_sim.reports (self-contained HTML pages); the old names point there."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rotochute_sim.reports.figures import PHASE_COLORS
from rotochute_sim.reports.fmt import html_table

__all__ = ["PHASE_COLORS", "html_table", "write_comparison_report"]


def write_comparison_report(comp: Any, directory: str | Path) -> Path:
    """index.html and the paper figures (PNG, SVG) of a compare.Comparison (rotochute_sim.reports.write_compare_report)."""
    from rotochute_sim.reports import write_compare_report

    return write_compare_report(comp, directory)
