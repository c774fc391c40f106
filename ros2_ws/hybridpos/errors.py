"""The exceptions of hybridpos. Each carries a message that names the thing, where, and what to do.

`exit_code` follows DESIGN §7: 2 for bad input (program, parameter, file), 1 for a run that failed.
"""

from __future__ import annotations


class HybridposError(Exception):
    """Base class; the CLI prints the message (no traceback) and exits with `exit_code`."""

    exit_code = 1


class BadInputError(HybridposError):
    """A file, parameter or option the user gave is wrong."""

    exit_code = 2


class ConfigError(BadInputError):
    """A configuration file or override is invalid (unknown key, wrong type, value out of range)."""


class ProgramError(BadInputError):
    """A G-code program is invalid. The message starts with PROGRAM:LINE:COL."""


class BagError(BadInputError):
    """A bag cannot be read, or lacks what the command needs."""


class RunFailed(HybridposError):
    """A run failed: a node crashed, timed out or saw a gap in the lockstep."""

    exit_code = 1


class LockstepError(RunFailed):
    """A message missing after the timeout, or a gap in a topic's stamps."""
