"""Errors a user can act on: each names what is wrong and where (file, line, key)."""


class UserError(Exception):
    """Base of every error that is the input's fault, not the program's; the CLI prints it as one line."""


class ParamError(UserError):
    """A parameter file or value is wrong (names the key and the file)."""


class TrialError(UserError):
    """A trial file is malformed (names the file, line or column and what was expected)."""


class CommandError(UserError):
    """A command (rotor speed, servo angle) is not a finite number or is out of range."""


class ModelDiverged(RuntimeError):
    """The integration produced a non-finite or runaway state; carries the reason and the time."""
