"""The controller contract: ``NAME(arm, camera, task)``, loaded from ``FILE.py:NAME`` or
``package.module:NAME``.

``arm`` is an Arm (the same interface whatever the backend), ``camera`` a Camera whose grab()
returns a Frame, ``task`` a TaskInfo: what the event's rules tell a competitor, the time limit
and the camera's calibration. Nothing of the simulator: a controller that needs the twin's
ground truth would not run on the robot.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ControllerError
from ..perception.calibration import Calibration
from .types import Briefing, Fixture

__all__ = ["TaskInfo", "Controller", "load_controller", "check_event", "BUILTIN"]

#: The built-in controllers: the state machine with each event's policy (rexarm_sim/controllers.py).
BUILTIN = "rexarm_sim.controllers:builtin"


@dataclass(frozen=True)
class TaskInfo:
    """A run's briefing, as a controller sees it.

    event: one of types.EVENTS; name: the task file's name; time_limit_s: simulated seconds
    from the controller's call (past it the next arm command or wait raises TimeUp);
    calibration: the calibration of the camera handed over (perception.BlockDetector takes
    it); fixtures, pair_colours, path_m: as in types.Briefing (the handout's information);
    speed_scale: the run's speed setting, a multiple of the speeds the controller was designed
    for (1: as designed; `rexarm rehearse --speed`); the built-in scales every move by it."""

    event: str
    name: str
    time_limit_s: float
    calibration: Calibration
    fixtures: tuple[Fixture, ...] = ()
    pair_colours: dict[int, str] = field(default_factory=dict)
    path_m: tuple[tuple[float, float], ...] = ()
    _log_state: Callable[[str, str, str], None] | None = field(default=None, repr=False, compare=False)
    speed_scale: float = 1.0

    @classmethod
    def of(
        cls,
        name: str,
        time_limit_s: float,
        calibration: Calibration,
        briefing: Briefing,
        log_state: Callable[[str, str, str], None] | None = None,
        speed_scale: float = 1.0,
    ) -> TaskInfo:
        return cls(
            briefing.event,
            name,
            float(time_limit_s),
            calibration,
            briefing.fixtures,
            dict(briefing.pair_colours),
            briefing.path_m,
            log_state,
            float(speed_scale),
        )

    @property
    def briefing(self) -> Briefing:
        """The same information as a Briefing (what the built-in policies take)."""
        return Briefing(self.event, self.fixtures, dict(self.pair_colours), self.path_m)

    def log_state(self, old: str, new: str, reason: str = "") -> None:
        """Show a state change of the controller in the run's recording (no-op without one)."""
        if self._log_state is not None:
            self._log_state(old, new, reason)


@dataclass(frozen=True)
class Controller:
    """A loaded controller: the reference it was given by and the callable."""

    ref: str
    fn: Callable[..., object]

    @property
    def where(self) -> Path | None:
        """The file the controller was loaded from (None for a module reference)."""
        module, _, _ = self.ref.rpartition(":")
        return Path(module).resolve() if _is_file_ref(module) else None


def _is_file_ref(module: str) -> bool:
    return module.endswith(".py") or "/" in module or "\\" in module


def _accepted() -> str:
    return f"accepted: FILE.py:NAME or package.module:NAME, e.g. {BUILTIN}"


def _import_file(path: Path, ref: str) -> object:
    if not path.is_file():
        raise ControllerError(f"controller {ref!r}: no such file {path} ({_accepted()})")
    digest = hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:10]
    name = f"rexarm_controller_{path.stem}_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ControllerError(f"controller {ref!r}: {path} cannot be imported as Python")
    module = importlib.util.module_from_spec(spec)
    folder = str(path.resolve().parent)
    if folder not in sys.path:  # its own helper modules beside it import as on the robot
        sys.path.insert(0, folder)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException as e:
        del sys.modules[name]
        raise ControllerError(f"controller {ref!r}: importing {path} raised {_describe(e)}") from e
    return module


def _import_module(module: str, ref: str) -> object:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name is not None and module.startswith(e.name):  # the module itself, not an import inside it
            raise ControllerError(f"controller {ref!r}: no module named {module!r} ({_accepted()})") from e
        raise ControllerError(f"controller {ref!r}: importing {module} raised {_describe(e)}") from e
    except Exception as e:
        raise ControllerError(f"controller {ref!r}: importing {module} raised {_describe(e)}") from e


def _describe(e: BaseException) -> str:
    """An exception in one line, with where it was raised."""
    if isinstance(e, SyntaxError):
        return f"SyntaxError: {e.msg} ({e.filename}:{e.lineno})"
    where = ""
    tb = e.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    if tb is not None:
        where = f" ({tb.tb_frame.f_code.co_filename}:{tb.tb_lineno})"
    return f"{type(e).__name__}: {e}{where}"


def load_controller(ref: str, base: Path | None = None) -> Controller:
    """Import the controller named by ``ref`` (a file relative to ``base``, default the working
    directory) and check it can be called as NAME(arm, camera, task)."""
    module, sep, attr = ref.rpartition(":")
    if not sep or not module or not attr:
        raise ControllerError(f"controller {ref!r}: expected MODULE:NAME ({_accepted()})")
    if _is_file_ref(module):
        path = Path(module) if Path(module).is_absolute() or base is None else base / module
        mod = _import_file(path, ref)
    else:
        mod = _import_module(module, ref)
    obj: object = mod
    for part in attr.split("."):
        if not hasattr(obj, part):
            names = sorted(
                n
                for n, v in vars(mod).items()
                if callable(v)
                and not n.startswith("_")
                and getattr(v, "__module__", None) == getattr(mod, "__name__", None)
            )
            raise ControllerError(
                f"controller {ref!r}: {module} has no {attr!r} (its functions and classes: "
                f"{', '.join(names) or 'none'})"
            )
        obj = getattr(obj, part)
    if not callable(obj):
        raise ControllerError(
            f"controller {ref!r}: {attr} is a {type(obj).__name__}, not callable as {attr}(arm, camera, task)"
        )
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        sig = None  # a builtin without a signature: taken on trust
    if sig is not None:
        try:
            sig.bind(None, None, None)
        except TypeError:
            raise ControllerError(
                f"controller {ref!r}: {attr}{sig} cannot be called as {attr}(arm, camera, task)"
            ) from None
    return Controller(ref, obj)


def check_event(controller: Controller, event: str) -> None:
    """Refuse, before any run, an event the controller says it does not play: a callable may
    list the events it plays in an ``events`` attribute (no attribute: any event)."""
    events = getattr(controller.fn, "events", None)
    if events is not None and event not in events:
        raise ControllerError(
            f"controller {controller.ref!r} plays {', '.join(events) or 'no event'}, not {event}"
        )
