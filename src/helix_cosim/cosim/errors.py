"""Exceptions of the co-simulation layer, each naming the file, key or signal at fault."""

from __future__ import annotations

from collections.abc import Collection
from typing import Any


class ScenarioError(ValueError):
    """Invalid scenario input, detected before anything runs."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source
        self.key = key
        super().__init__(f"{source}: {key}: {message}")


def check_keys(source: str, where: str, table: Any, allowed: Collection[str]) -> dict[str, Any]:
    """``table`` (the scenario's table ``where``, "" for the top level) when it is a table of
    ``allowed`` keys only; else a ScenarioError naming the file, the first unknown key
    (``layout.spacng``) and the allowed keys. The one unknown-key check of every scenario
    table."""
    if not isinstance(table, dict):
        raise ScenarioError(source, where, f"must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ScenarioError(
            source, f"{where}.{unknown[0]}" if where else unknown[0],
            f"unknown key; allowed keys: {', '.join(sorted(allowed))}",
        )
    return table


class SimulationError(RuntimeError):
    """A failure during the run (FMU error, NaN); the partial results are on disk."""

    def __init__(self, time: float, message: str) -> None:
        self.time = time
        super().__init__(f"at t = {time:.6g} s: {message}")


class RunInterrupted(SimulationError):
    """The run stopped on SIGINT or SIGTERM at a macro step; the results so far are on disk.

    ``exit_code`` is what a shell reports for that signal (128 + number: 130, 143).
    """

    def __init__(self, time: float, signum: int) -> None:
        import signal

        self.signum = signum
        self.exit_code = 128 + signum
        name = signal.Signals(signum).name
        super().__init__(time, f"interrupted by {name}")


class ResultsFolderError(RuntimeError):
    """The results folder cannot be used: it exists (no overwrite), another run holds it, or
    it became unwritable during the run. The message is one line and names the folder."""


class ResultsWriteError(SimulationError):
    """The results folder became unwritable during the run (one-line message naming it);
    the files there hold what was written before."""


class SystemDefinitionError(ValueError):
    """A malformed :class:`~helix_cosim.cosim.system.System` (unknown unit or variable, wrong
    causality, an input with two sources ...), detected before any FMU is instantiated."""
