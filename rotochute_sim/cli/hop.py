"""`rotochute hop`: simulate one hop (or a drop) and write its plots and a CSV (the work: rotochute_sim.scenarios.hop)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rotochute_sim.errors import UserError
from rotochute_sim.model.vehicle import InitialCondition, build_model
from rotochute_sim.scenarios.hop import hop_plots, hop_setting_problem, hop_text, run_hop, write_hop_csv

__all__ = ["configure_parser", "run", "hop_plots"]


def configure_parser(p: argparse.ArgumentParser) -> None:
    """Options of `rotochute hop`."""
    p.add_argument(
        "--rpm",
        type=float,
        default=2540.0,
        help="the hop's rotor speed command, rpm, reached after the paper's throttle ramp (params/scenarios.yaml "
        "hop_ramp_*: 87.7 %% of it for the first 0.234 s), as reproduce and sweep fly a hop (default 2540; 0 for a drop "
        "with --init altitude=...)",
    )
    p.add_argument("--pulse", type=float, default=1.2, help="pulse width, s (default 1.2)")
    p.add_argument("--psi-im", type=float, default=180.0, help="internal-mass angle psi_IM, deg (default 180)")
    p.add_argument(
        "--init", default=None, help="start in the air instead of at rest: altitude=1.2,roll=4,... (m, deg, m/s, deg/s)"
    )
    p.add_argument("--duration", type=float, default=3.0, help="simulated time, s (default 3)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change a parameter (file units), e.g. contact.mu=2.5",
    )
    p.add_argument("--params", action="append", default=[], metavar="overlay.yaml", help="parameter overlay")
    p.add_argument(
        "--effect", action="append", default=[], metavar="E", help="extra effect: library name or file.py:Class"
    )
    p.add_argument("--out", default="out/hop", help="folder for hop.csv and the plots (default out/hop)")


def run(args: argparse.Namespace) -> int:
    """Simulate, write hop.csv and hop.png, print the apex, range and peaks."""
    if not args.duration > 0:
        raise UserError(f"--duration must be > 0 s, got {args.duration:g}")
    model = build_model(args.params, args.set, args.effect)
    for flag, name, value in (
        ("--rpm", "rpm", args.rpm),
        ("--pulse", "pulse_s", args.pulse),
        ("--psi-im", "psi_im_deg", args.psi_im),
    ):
        problem = hop_setting_problem(model, name, value)
        if problem:
            raise UserError(f"{flag}: {problem}")
    init = InitialCondition.parse(args.init) if args.init else None
    print(f"simulating {args.duration:.1f} s ({model.n_states} states, dt {model.dt * 1e3:.2f} ms)...", file=sys.stderr)
    tr = run_hop(model, args.rpm, args.pulse, args.psi_im, args.duration, init=init)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv = write_hop_csv(tr, out / "hop.csv")
    plots = hop_plots(tr, out, f"hop: {args.rpm:.0f} rpm for {args.pulse:.2f} s, psi_IM {args.psi_im:.0f} deg")
    print(hop_text(tr))
    if "diverged" in tr.meta:
        print(f"warning: the integration diverged {tr.meta['diverged']}", file=sys.stderr)
    for p in [csv, *plots]:
        print(f"wrote {p}")
    return 0
