"""Lost human data: the supervisor receives nothing (``None``) during the fault windows."""

from __future__ import annotations

from safestop.faults.schedule import Windows
from safestop.supervisor.supervisor import HumanObservation


class Dropout:
    """A ``human_filter`` that drops every observation inside ``windows``.

    Parameters
    ----------
    windows
        When the data is lost (e.g. 5, 50 or 500 ms at every pass of the person).

    Attributes
    ----------
    injected
        Cycles whose observation was dropped so far.
    """

    def __init__(self, windows: Windows) -> None:
        self.windows = windows
        self.injected = 0

    def __call__(self, t: float, obs: HumanObservation) -> HumanObservation | None:
        if self.windows.active(t):
            self.injected += 1
            return None
        return obs
