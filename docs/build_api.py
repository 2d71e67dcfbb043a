"""Build the API reference (HTML, pdoc) of ``import rotochute_sim as rs``: ``python docs/build_api.py [OUT]`` (default docs/api).

``make docs`` runs it; test/test_api.py builds it into a temporary folder and checks that every
name of ``rotochute_sim.__all__`` is on the front page.
"""

from __future__ import annotations

import sys
from pathlib import Path

#: the documented modules: the package top (its __all__ is the public API), the API modules,
#: the effect contract and library, and the result classes' modules
MODULES = (
    "rotochute_sim",
    "rotochute_sim.api",
    "rotochute_sim.analysis.replay",
    "rotochute_sim.analysis.compare",
    "rotochute_sim.analysis.diagnose",
    "rotochute_sim.analysis.fit",
)


def build(out: str | Path) -> Path:
    """Write the reference into out; returns its index.html."""
    import pdoc
    import pdoc.render

    pdoc.render.configure(docformat="restructuredtext", footer_text="rotochute_sim API")
    out = Path(out)
    pdoc.pdoc(*MODULES, output_directory=out)
    return out / "index.html"


if __name__ == "__main__":
    index = build(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent / "api")
    print(f"API reference: {index}")
