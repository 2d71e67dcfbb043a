"""Each HTML report renders in a real browser (headless Chromium): no script errors, every figure drawn, the verdict on the page, 1280 px wide.

Chromium is Debian's ``chromium`` package (``make setup-browser`` installs it as root; CI runs
that first). One run per page: ``--dump-dom`` gives the DOM after the scripts ran, where the
page's probe (reports.page) wrote its width, figure boxes and script errors; ``--screenshot``
of the same run shows whether each figure's box holds a drawing (pixel spread, ink share).
"""

from __future__ import annotations

import functools
import json
import math
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="headless Chromium not found: run `make setup-browser` (as root) to render the reports"
)
WIDTH = 1280
RPM = math.pi / 30.0


@functools.cache
def _trials():
    """Two short hops (psi 180 and 0 deg) in a world with a climb inflow the shipped model lacks."""
    from rotochute_sim.cli.simulate import simulate_trial
    from rotochute_sim.model.simulator import Commands
    from rotochute_sim.model.vehicle import build_model

    world = build_model(effects=["climb_inflow:k=0.15"])
    out = []
    for i, (rpm, psi) in enumerate(((3000, math.pi), (3200, 0.0))):
        c = Commands(np.array([0.0, 0.2, 0.9]), np.array([0.0, rpm * RPM, 0.0]), np.full(3, psi))
        out.append(simulate_trial(world, c, duration=2.0, seed=5 + i, name=f"hop{'AB'[i]}"))
    return out


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """compare of the shipped model: its page."""
    from rotochute_sim.analysis.compare import compare_trials
    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.reports import write_compare_report

    d = tmp_path_factory.mktemp("reports")
    comp = compare_trials(_trials(), build_model())
    return d, comp, write_compare_report(comp, d / "compare_before")


@pytest.fixture(scope="module")
def story(compared):
    """diagnose, fit, compare again (the demo's steps on the small trials) and the story page."""
    from rotochute_sim.analysis.calibrate import calibrate
    from rotochute_sim.analysis.compare import compare_trials
    from rotochute_sim.analysis.diagnose import diagnose
    from rotochute_sim.analysis.fit import fit
    from rotochute_sim.model.vehicle import build_model
    from rotochute_sim.reports import (
        write_calibrate_report,
        write_compare_report,
        write_diagnose_report,
        write_fit_report,
        write_story,
    )

    d, _, _ = compared
    model = build_model()
    diag = diagnose(_trials(), model, with_params=False, quiet=True)
    best = diag.best or diag.candidates[0].name
    res = fit(_trials(), model, best, max_iter=1, start=diag.candidates[0].params, quiet=True)
    spec = f"{best}:" + ",".join(f"{k}={v}" for k, v in res.params.items())
    after = compare_trials(_trials(), build_model(effects=[spec]))
    pages = {
        "diagnose": write_diagnose_report(diag, d / "diagnose"),
        "fit": write_fit_report(res, d / "fit"),
        "calibrate": write_calibrate_report(
            calibrate(_trials(), model, ["rotor.thrust_lin", "vehicle.cd_powered"], max_nfev=3, quiet=True),
            d / "calibrate",
        ),
        "compare_after": write_compare_report(after, d / "compare_after"),
    }
    pages["story"] = write_story(
        d,
        compare_before=d / "compare_before",
        compare_after=d / "compare_after",
        diagnose=d / "diagnose",
        fit=d / "fit",
    )
    return diag, res, pages


def render(page: Path, height: int = 9000) -> dict:
    """Open page in headless Chromium at WIDTH px: the probe's record, the verdict text, console errors, each figure's pixels."""
    shot = page.with_suffix(".shot.png")
    for attempt in range(2):  # a headless run that hangs (seen once on a machine at load 20) is tried once more
        with (
            tempfile.TemporaryDirectory() as profile
        ):  # its own profile: runs elsewhere on the machine do not interfere
            cmd = [
                CHROMIUM,
                "--headless",
                "--disable-gpu",
                "--no-sandbox",
                "--hide-scrollbars",
                "--enable-unsafe-swiftshader",  # software WebGL for the 3-D view
                "--no-first-run",
                f"--user-data-dir={profile}",
                f"--window-size={WIDTH},{height}",
                "--virtual-time-budget=4000",
                "--enable-logging=stderr",
                "--v=0",
                "--dump-dom",
                f"--screenshot={shot}",
                page.resolve().as_uri(),
            ]
            try:
                r = subprocess.run(cmd, capture_output=True, text=True, timeout=180)  # ~5 s on an idle machine
                break
            except subprocess.TimeoutExpired:
                if attempt:
                    raise
    m = re.search(r'<pre id="page-probe"[^>]*>(.*?)</pre>', r.stdout, re.S)
    assert m and m.group(1), f"the page's probe did not run: {r.stderr[-500:]}"
    probe = json.loads(m.group(1))
    if probe["height"] > height:  # taller than the window: again with the page's height
        return render(page, probe["height"] + 100)
    console = [ln for ln in r.stderr.splitlines() if "CONSOLE" in ln and ("Uncaught" in ln or ":ERROR:CONSOLE" in ln)]
    v = re.search(r'<p id="verdict">(.*?)</p>', r.stdout, re.S)
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    return {"probe": probe, "verdict": v.group(1) if v else "", "console": console, "img": img}


def check_page(page: Path, n_figures: int, verdict_has: str) -> dict:
    """The common checks: no script error, n_figures drawn and non-blank, the verdict, no horizontal scroll at 1280 px."""
    out = render(page)
    p = out["probe"]
    assert p["errors"] == [] and out["console"] == [], (p["errors"], out["console"])
    assert p["scrollWidth"] <= WIDTH, f"{page}: {p['scrollWidth']} px wide, wider than {WIDTH} px"
    assert verdict_has in out["verdict"], out["verdict"]
    assert len(p["figures"]) == n_figures
    img = out["img"]
    for f in p["figures"]:
        assert f["drawn"], f
        y0, x0 = int(f["y"]), int(f["x"])
        box = img[y0 : y0 + int(f["h"]), x0 : x0 + int(f["w"])]
        assert box.size > 0, f
        # curves: near-black (measured, residual) or saturated (models, effect) pixels; a blank plotly figure
        # has only light grid lines and #444 tick labels (luminance 68), neither of which counts
        lum = box.mean(axis=2)
        sat = box.max(axis=2) - box.min(axis=2)
        curve_px = int(np.count_nonzero((lum < 40) | (sat > 100)))
        assert curve_px > 500, (page.name, f["id"], curve_px)
    return out


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_compare_page_renders(compared):
    """compare: per trial position/attitude, other channels, ground track, 3-D view (4 figures per trial)."""
    _, comp, page = compared
    check_page(page, 4 * len(comp.trials), "mm RMS in position")
    assert sorted(p.name for p in page.parent.glob("*_motion.*")) == [
        f"hop{c}_motion.{e}" for c in "AB" for e in ("png", "svg")
    ]


@pytest.mark.slow
@pytest.mark.timeout(1800)  # the fixture diagnoses and fits: minutes on a loaded machine
def test_story_page_renders(story):
    """The story: verdict first, the flights before/after, the error falling, residual loads; links to every step."""
    diag, res, pages = story
    out = check_page(pages["story"], 3 * 2 + 3 + 2, "position error falls from")
    assert diag.best and diag.best in out["verdict"]
    html = pages["story"].read_text()
    for k in ("compare_before", "diagnose", "fit", "compare_after"):
        assert f"{k}/index.html" in html


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_diagnose_fit_calibrate_pages_render(story):
    """diagnose (steps, what the trials could have shown, residual loads per trial), fit (error per evaluation, per
    phase) and calibrate (constants, before/after, per phase)."""
    diag, res, pages = story
    # the steps, what the trials could have shown (when some effect left out has a bound), a figure per trial
    shown = any(v.to_dict()["smallest_share"] for v in diag.visibility)
    check_page(pages["diagnose"], 1 + shown + len(diag.residuals), diag.verdict[:30])
    check_page(pages["fit"], 2, "position error falls from")  # the error per evaluation, and per phase
    check_page(pages["calibrate"], 1, "position error falls from")  # constants and before/after; per phase


def test_plan_page_renders(tmp_path):
    """plan: the trial to fly next in a sentence and the commands of the best ones (the documented JSON shape)."""
    from rotochute_sim.reports import write_plan_report

    doc = {
        "trials": [
            {
                "kind": "hop",
                "commands": [  # rows, as plan's --json writes them
                    {"time_s": t, "rotor_speed_cmd_rpm": c, "servo_cmd_deg": 180.0}
                    for t, c in ((0.0, 0.0), (0.2, r), (0.2 + w, 0.0), (1.5, 0.0))
                ],
                "score": 10.0 / (i + 1),
                "why": f"climbing for {w:.1f} s at {r} rpm separates the explanations",
                "predicted_separation_mm": 30.0 / (i + 1),
            }
            for i, (w, r) in enumerate(((0.6, 3400), (0.4, 3000), (0.8, 3600)))
        ]
    }
    check_page(write_plan_report(doc, tmp_path / "plan"), 1, "Fly trial #1 next: climbing for 0.6 s")
