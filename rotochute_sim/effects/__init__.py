"""Physical effects: named extra loads that can be switched on, off and fitted (spec docs/EFFECTS.md).

A user writes::

    from rotochute_sim.effects import Effect

    class RoomDraft(Effect):
        name = "room_draft"
        params = {"wind_x": 0.0, "wind_y": 0.0}
        def loads(self, s):
            ...
            return force_B, moment_B

and loads it by library name (``--effect climb_inflow``, ``--effect climb_inflow:k=0.2``)
or from a file (``--effect path/to/file.py:RoomDraft``, ``...:RoomDraft:wind_x=0.3``).
``library`` is the library module, ``library_effects()`` its name -> class dict.
"""

from rotochute_sim.effects.contract import Effect, EffectError, moves_motor
from rotochute_sim.effects.loader import effect_spec, library_effects, load_effect

__all__ = ["Effect", "EffectError", "effect_spec", "library_effects", "load_effect", "library", "moves_motor"]


def __getattr__(name: str):
    """``effects.library``: the library module (its classes compiled into the dynamics), imported on first use."""
    if name == "library":
        import importlib

        return importlib.import_module("rotochute_sim.effects.library")
    raise AttributeError(f"module 'rotochute_sim.effects' has no attribute {name!r}")
