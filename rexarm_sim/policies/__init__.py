"""The built-in event policies: what each event wants done next, decided from the camera's
detections only (the state machine, control/state_machine.py, carries the moves out).

Robot code: a policy sees a Briefing (rehearsal/types.py: what the event's rules tell a
competitor) and detections, never the simulator. Each policy's tunables are one frozen
dataclass beside it (``PickNStackParams``, ...), passed as ``params``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from ..control.state_machine import Policy
from ..errors import FileFormatError
from ..rehearsal.types import Briefing

__all__ = ["POLICIES", "policy_for", "available"]

#: Event -> "module:factory" of its policy; a factory takes the run's Briefing.
POLICIES: dict[str, str] = {
    "pick_n_stack": f"{__name__}.stacking:PickNStack",
    "stack_em_high": f"{__name__}.stacking:StackEmHigh",
    "wacky_pick_n_place": f"{__name__}.wacky:WackyPickNPlace",
    "line_em_up": f"{__name__}.line_up:LineEmUp",
    "block_mover": f"{__name__}.block_mover:BlockMover",
}


def _factory(event: str) -> Callable[[Briefing], Policy] | None:
    module, _, name = POLICIES.get(event, ":").partition(":")
    if not module:
        return None
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name != module:  # a real import error inside the module
            raise
        return None
    return getattr(mod, name, None)


def available() -> list[str]:
    """Events that have a policy."""
    return sorted(e for e in POLICIES if _factory(e) is not None)


def policy_for(event: str, briefing: Briefing) -> Policy:
    """The event's policy for one run."""
    make = _factory(event)
    if make is None:
        raise FileFormatError(f"no controller for event {event!r} yet; available: {', '.join(available())}")
    return make(briefing)
