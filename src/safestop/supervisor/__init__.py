"""The online supervisor (one ``update`` per control cycle)."""

from safestop.supervisor.supervisor import (
    Command,
    Diagnostics,
    HumanObservation,
    State,
    Supervisor,
    SupervisorOutput,
    SupervisorSettings,
)

__all__ = ["Command", "Diagnostics", "HumanObservation", "State", "Supervisor", "SupervisorOutput",
           "SupervisorSettings"]
