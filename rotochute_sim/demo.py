"""`rotochute demo`: the main job, told end to end (README "The main job")."""
from __future__ import annotations

import argparse
from pathlib import Path


def configure_parser(p: argparse.ArgumentParser) -> None:
    """Options of `rotochute demo`."""
    p.add_argument("--out", default="demo_out", help="folder for everything the demo writes (default demo_out)")


def run(args: argparse.Namespace) -> int:
    """Simulate a flight-test hop and write its plots (the validation story is added as it lands)."""
    from rotochute_sim import cmd_hop

    ns = argparse.Namespace(rpm=2540.0, pulse=1.2, psi_im=180.0, init=None, duration=3.0, set=[], params=[], effect=[],
                            out=str(Path(args.out) / "hop"))
    return cmd_hop.run(ns)
