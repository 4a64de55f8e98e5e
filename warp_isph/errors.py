"""Exceptions that carry a message meant for the user (the CLI prints it on one line)."""


class WarpISPHError(Exception):
    """Base class of the errors warp_isph raises on purpose."""


class CaseError(WarpISPHError, ValueError):
    """A case file or an override is invalid (CLI exit code 2).

    Messages read ``KEY: problem`` (``KEY`` the case key, e.g. ``motion.period``); ``key``, where
    set, names the key of a message that starts otherwise (a motion table's faults start with its
    path)."""

    key: str | None = None


class SimulationError(WarpISPHError, RuntimeError):
    """A run could not go on (blow-up, divergence, lost particles; CLI exit code 1)."""


class OutputError(WarpISPHError, OSError):
    """A run's files could not be written (a full disk, a lost folder; CLI exit code 1)."""
