"""Options and helpers shared by the sub-commands: the backend option, atomic writes, and the
E-stop key that every motion command watches."""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import select
import sys
import tempfile
import termios
import threading
import tty
from pathlib import Path

from ..arm import Arm, backend_names, make_arm
from ..errors import BackendError
from ..plant import Plant, load_plant

__all__ = ["add_backend_option", "add_plant_option", "add_log_option", "add_randomize_options", "plant_of",
           "randomization_of", "speed_of", "open_arm", "bridge_log",
           "write_json", "write_text", "write_bytes", "EStopped", "EStopKey", "ESTOP_KEYS", "restore_terminals"]

#: Keys that stop the arm while a motion command runs on a terminal (besides Ctrl-C).
ESTOP_KEYS = "e "
_POLL_S = 0.05  # how often the key thread looks at its stop flag [s] (wall clock)


def add_backend_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--backend",
        default="sim",
        help=f"arm backend (default: sim; available: {', '.join(backend_names())})",
    )
    p.add_argument("--port", help="Dynamixel bus for --backend hw: a serial port, the pty of `rexarm bus serve`, "
                   "or 'virtual' (a virtual bus in this process)")


def add_plant_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plant", metavar="FILE",
                   help="the simulated world's physics: a plant file (keys of models/rexarm/plant.toml, any subset; "
                        "default nominal). The controller's own model stays nominal")


def add_randomize_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--randomize", nargs="?", const="default", metavar="SPEC",
                   help="each seed draws the world's plant from ranges (over --plant's values): SPEC is default "
                        "(models/rexarm/randomize.toml), none or a randomization file, then KEY=LO:HI or KEY=VALUE "
                        "overrides, comma-separated (e.g. default,blocks.friction=0.4:0.7)")
    p.add_argument("--speed", type=float, default=1.0, metavar="SCALE",
                   help="the controller's speed setting: a multiple of its designed move speeds (default 1; "
                        "the built-in scales every transit, approach and line by it; 0.1-3)")


def randomization_of(args: argparse.Namespace):  # noqa: ANN201  (Randomization | None)
    """The randomisation of --randomize (None without it), announced on stdout."""
    spec = getattr(args, "randomize", None)
    if spec is None:
        return None
    from ..randomize import parse_spec

    r = parse_spec(spec)
    print(f"randomize: {spec} ({len(r.ranges)} plant key{'s' if len(r.ranges) != 1 else ''} drawn per seed)", flush=True)
    return r


def speed_of(args: argparse.Namespace) -> float:
    """--speed, checked: FileFormatError naming the accepted range."""
    from ..control.pace import MAX_SCALE, MIN_SCALE
    from ..errors import FileFormatError

    v = getattr(args, "speed", 1.0)
    if not MIN_SCALE <= v <= MAX_SCALE:
        raise FileFormatError(f"--speed must be {MIN_SCALE:g}-{MAX_SCALE:g} (a multiple of the controller's designed "
                              f"speeds), got {v:g}")
    return v


def add_log_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--log", metavar="FILE.h5", help="with --backend hw: log every control cycle (commands, positions, "
                   "speeds, loads, voltages) and camera looks to an HDF5 file, for `rexarm sysid fit`")


def bridge_log(arm: Arm, path: str | None, plant: Plant | None = None):  # noqa: ANN201 (BridgeLog | nullcontext)
    """Attach a BridgeLog at ``path`` to an hw arm (a context manager; nothing without a path)."""
    import contextlib

    if path is None:
        return contextlib.nullcontext()
    from ..sysid.log import open_bridge_log

    return open_bridge_log(arm, path, plant)


def plant_of(args: argparse.Namespace) -> Plant | None:
    """The plant of --plant (None without it), announced on stdout like the backend."""
    path = getattr(args, "plant", None)
    if path is None:
        return None
    plant = load_plant(path)
    changed = plant.differences()
    keys = sum(len(t) for t in changed.get("joints", {}).values()) + sum(len(t) for k, t in changed.items() if k != "joints")
    print(f"plant: {path} ({keys} parameter{'s' if keys != 1 else ''} off nominal)", flush=True)
    return plant


def open_arm(args: argparse.Namespace, **kwargs: object) -> Arm:
    """Create the chosen backend and print which one is active (always, on stdout). With
    --plant, the twin it drives (sim, or hw over --port virtual) is built from that plant."""
    port = getattr(args, "port", None)
    if port is not None and args.backend != "hw":
        raise BackendError(f"--port is only for --backend hw, got --backend {args.backend}")
    if getattr(args, "plant", None) is not None:
        if args.backend == "hw" and port != "virtual":
            raise BackendError("--plant sets the simulated world's physics: it needs --backend sim or --port virtual, "
                               f"got --backend hw --port {port}")
        if "twin" not in kwargs:  # a twin given was built from the plant by the caller
            from ..twin import Twin

            kwargs["twin"] = Twin(plant=plant_of(args))
    arm = make_arm(args.backend, **({"port": port} if port is not None else {}), **kwargs)
    print(f"backend: {arm.describe()}", flush=True)
    return arm


def write_text(path: str | Path, text: str) -> None:
    """Write a text file atomically: a failed or interrupted run never leaves a half-written file."""
    write_bytes(path, text.encode())


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write a file atomically."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: str | Path, doc: dict) -> None:
    """Write JSON atomically."""
    write_text(path, json.dumps(doc, indent=2) + "\n")


class EStopped(KeyboardInterrupt):
    """The E-stop key was pressed. A KeyboardInterrupt, so it takes Ctrl-C's path: the arm's
    context manager releases torque and the command exits 130."""


def _raise_in_main(exc: type[BaseException] | None) -> None:
    """Have the main thread raise exc at its next bytecode (None: cancel one not yet raised)."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(threading.main_thread().ident), ctypes.py_object(exc) if exc else None)


# Terminals put in cbreak mode and not yet restored. The key's exception arrives in the main
# thread asynchronously, so it can land before a context's __exit__ runs (e.g. inside __enter__);
# the CLI restores whatever is left here on its way out.
_UNRESTORED: dict[int, list] = {}


def _restore(fd: int | None) -> None:
    attrs = _UNRESTORED.pop(fd, None) if fd is not None else None
    if attrs is not None:
        try:
            termios.tcsetattr(fd, termios.TCSADRAIN, attrs)
        except (OSError, termios.error):  # the terminal has gone: nothing left to restore
            pass


def restore_terminals() -> None:
    """Restore every terminal an EStopKey left in cbreak mode (the CLI calls this on exit)."""
    for fd in list(_UNRESTORED):
        _restore(fd)


class EStopKey:
    """While active (a context manager), a background thread reads single keys from a terminal
    and, on any of ESTOP_KEYS, stops the arm: ``arm.estop()`` where the backend has one (the hw
    backend releases torque within one control cycle, from any thread), then EStopped is raised
    in the main thread, so the motion in progress ends and the arm's context releases torque
    (the sim backend within one trajectory sample).

    Active only when ``fd`` (default stdin) is a terminal and this is the main thread; ``fd``
    may be any readable descriptor (a pipe in tests). The terminal is in cbreak mode meanwhile
    (keys arrive one by one, unechoed) and restored on exit. A key pressed while the context
    exits still raises EStopped from it.
    """

    def __init__(self, arm: Arm | None = None, fd: int | None = None, *, announce: bool = True) -> None:
        self.arm = arm
        self.announce = announce
        if fd is None:
            try:
                fd = sys.stdin.fileno() if sys.stdin is not None and sys.stdin.isatty() else None
            except (ValueError, OSError):  # stdin closed or replaced (pytest's capture)
                fd = None
        self.fd = fd
        self.pressed: str | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> EStopKey:
        if self.fd is None or threading.current_thread() is not threading.main_thread():
            return self
        if os.isatty(self.fd):
            _UNRESTORED.setdefault(self.fd, termios.tcgetattr(self.fd))  # nested: the outermost state
            tty.setcbreak(self.fd, termios.TCSANOW)
        self._thread = threading.Thread(target=self._watch, name="estop-key", daemon=True)
        try:
            self._thread.start()
            if self.announce:
                print("E-stop: press 'e' or space (or Ctrl-C) to stop the arm", file=sys.stderr, flush=True)
        except BaseException:  # the key's exception can land here, where no __exit__ follows
            self._stop.set()
            self._thread.join()
            self._thread = None
            _restore(self.fd)
            raise
        return self

    def __exit__(self, exc_type: object, exc: BaseException | None, tb: object) -> None:
        if self._thread is None:
            return
        try:
            with self._lock:
                self._stop.set()
                if self.pressed is not None:
                    _raise_in_main(None)  # not raised yet: raised below instead
            self._thread.join()
        finally:
            self._thread = None
            _restore(self.fd)
        if self.pressed is not None and not isinstance(exc, EStopped):
            raise EStopped(f"E-stop key {self.pressed!r}") from exc

    def _watch(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.fd], [], [], _POLL_S)
            if not ready:
                continue
            try:
                key = os.read(self.fd, 1).decode(errors="replace")
            except OSError:
                return
            if not key:  # end of input: nothing more to watch
                return
            if key in ESTOP_KEYS:
                self.press(key)
                return

    def press(self, key: str = "e") -> None:
        """Stop the arm now (what the key does; callable from any thread)."""
        with self._lock:
            if self._stop.is_set() or self.pressed is not None:
                return
            self.pressed = key
            print(f"E-stop ({key!r} pressed): stopping the arm, torque released", file=sys.stderr, flush=True)
            stop = getattr(self.arm, "estop", None)
            if callable(stop):
                stop()
            _raise_in_main(EStopped)
