"""The user guide and the docs pages link only to what exists: every relative link in README.md and docs/*.md
names a file of the repository and, with a #fragment, a heading of that file (GitHub's anchor rules)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, markup and punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Every heading anchor of a markdown page (code blocks left out)."""
    text = FENCE.sub("", page.read_text())
    return {anchor(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+)$", text, re.M)}


def test_the_anchor_rule_is_githubs():
    """A few headings of these pages, with the anchors GitHub gives them."""
    assert anchor("The suite's time") == "the-suites-time"
    assert anchor("The demo, run by run") == "the-demo-run-by-run"
    assert anchor("What to fly next (`rotochute plan`)") == "what-to-fly-next-rotochute-plan"
    assert anchor("All cores (`bench/bench_parallel.py`)") == "all-cores-benchbench_parallelpy"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_reaches_a_file_and_its_heading(page):
    """Each [text](target) that is not a web address names an existing file and, with #fragment, a heading of it."""
    text = FENCE.sub("", page.read_text())
    bad = []
    for target in LINK.findall(text):
        if re.match(r"[a-z]+://|mailto:", target):
            continue
        path, _, frag = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            bad.append(f"{target}: no file {dest.relative_to(ROOT) if dest.is_relative_to(ROOT) else dest}")
        elif frag and dest.suffix == ".md" and frag not in anchors(dest):
            bad.append(f"{target}: no heading '#{frag}' in {dest.name}")
    assert not bad, f"{page.name}: " + "; ".join(bad)
