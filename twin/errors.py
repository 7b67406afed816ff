"""Errors the CLI turns into exit codes: BadInput -> 2 (one line naming the field), a run that
failed while running (SimulationFailed: diverged, or its controller failed) -> 1, with
everything recorded up to the failure written out.

The rule: what can be checked before a run starts is ``BadInput`` and nothing runs; what
happens while it runs is a ``SimulationFailed`` carrying the record so far (``rollout``) and
the simulated time of the failure."""

from __future__ import annotations


class BadInput(ValueError):
    """Invalid user input; ``field`` names the offending scenario key or CLI flag."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self._message = message

    def renamed(self, field: str) -> BadInput:
        """The same refusal naming ``field`` instead (a flag, or the entry of a file)."""
        return BadInput(field, self._message)

    def __reduce__(self):        # picklable, so it crosses process and Dask boundaries intact
        return type(self), (self.field, self._message), self.__dict__


class SimulationFailed(RuntimeError):
    """A run stopped before its end at simulated time ``time_s``; ``rollout`` is set by the
    loop to the record of the samples done before the failure."""

    def __init__(self, time_s: float, message: str):
        super().__init__(message)
        self.time_s = time_s
        self.rollout = None

    def __reduce__(self):        # picklable (the subclasses' own arguments in their __dict__)
        return _rebuild, (type(self), self.args), self.__dict__


class SimulationDiverged(SimulationFailed):
    """The simulation blew up; the message gives the simulated time and the quantity."""

    def __init__(self, time_s: float, quantity: str, value: float):
        super().__init__(time_s, f"simulation diverged at t = {time_s:.4f} s: "
                                 f"{quantity} = {value!r}")
        self.quantity = quantity
        self.value = value


class ControllerFailed(SimulationFailed):
    """The controller raised an exception (the ``__cause__``) or returned currents that are
    not two finite numbers, at the sample of ``time_s``."""

    def __init__(self, time_s: float, problem: str):
        super().__init__(time_s, f"controller failed at t = {time_s:.4f} s: {problem}")
        self.problem = problem


class JobInterrupted(RuntimeError):
    """A long job (a campaign) stopped by its surroundings: its Dask scheduler was lost or a
    worker process died. The message says what was kept and how to resume; exit 1."""


def _rebuild(cls: type, args: tuple) -> BaseException:
    """An exception of ``cls`` with ``args`` without calling its ``__init__`` (unpickling);
    its attributes come back from the pickled ``__dict__``."""
    e = cls.__new__(cls)
    e.args = args
    return e
