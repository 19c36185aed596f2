"""Transport: dynamixel-sdk's PortHandler opened exclusively, and the bridge's two clocks.

WallClock is real time (real hardware); BusClock is the virtual bus's clock device (lockstep:
the twin's time, waiting steps the twin; see virtual_bus.py).
"""

from __future__ import annotations

import errno
import os
import select
import termios
import threading
import time
from typing import TYPE_CHECKING

import serial
from dynamixel_sdk import PortHandler

from ..errors import HardwareError
from .clock_device import CLOCK_ID, CLOCK_REGS

if TYPE_CHECKING:
    from .bridge import Bridge

__all__ = ["Port", "PortLost", "PORT_ERRORS", "port_error_reason", "open_port", "WallClock", "BusClock"]

#: What pyserial and termios raise when the port goes away under an open handle (USB cable
#: pulled, the pty of `rexarm bus serve` closed).
PORT_ERRORS = (OSError, termios.error, serial.SerialException)


class PortLost(HardwareError):
    """The serial port stopped working under an open handle."""


def port_error_reason(e: BaseException) -> str:
    """One line for a port error: termios.error (5, 'Input/output error') -> the text."""
    if isinstance(e, OSError) and e.strerror:
        return e.strerror
    if isinstance(e, termios.error) and len(e.args) == 2:
        return str(e.args[1])
    return str(e).splitlines()[0] if str(e) else type(e).__name__


class Port(PortHandler):
    """The SDK's PortHandler, opened exclusively, waiting in select() instead of spinning,
    with the status timeout computed from the profile's latency timer (the SDK fixes 16 ms)."""

    latency_timer_ms = 16.0

    def __init__(self, port_name: str) -> None:
        super().__init__(port_name)
        self.abort = threading.Event()  # set by an E-stop: the status wait in flight ends now

    def isPacketTimeout(self) -> bool:  # noqa: N802 (SDK name)
        return self.abort.is_set() or super().isPacketTimeout()

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 (SDK name)
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_timer_ms + 2.0

    def setupPort(self, cflag_baud: int) -> bool:  # noqa: N802 (SDK name)
        if self.is_open:
            self.closePort()
        self.ser = serial.Serial(port=self.port_name, baudrate=self.baudrate, bytesize=serial.EIGHTBITS,
                                 timeout=0, exclusive=True)
        self.is_open = True
        self.ser.reset_input_buffer()
        self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
        return True

    # Reads and writes go to the file descriptor directly: the syscalls and errors of pyserial's
    # read() / write(), without its per-call select() and timeout bookkeeping, which the SDK's
    # receive loop would pay several times per status packet.
    def readPort(self, length: int) -> bytes:  # noqa: N802
        """Up to `length` bytes that have arrived; if none, wait up to 0.5 ms for some."""
        fd = self._fd()
        data = _read(fd, length)
        if not data and select.select([fd], [], [], 0.0005)[0]:
            data = _read(fd, length)
            if not data:  # readable but empty: what a vanished device looks like (pyserial's test)
                raise serial.SerialException("device reports readiness to read but returned no data "
                                             "(device disconnected or multiple access on port?)")
        return data

    def writePort(self, packet) -> int:  # noqa: N802
        data = bytes(packet)
        fd, n = self._fd(), 0
        while n < len(data):
            try:
                n += os.write(fd, data[n:])
            except OSError as e:
                if e.errno not in _RETRY_ERRNOS:
                    raise serial.SerialException(f"write failed: {e}") from e
                select.select([], [fd], [], None)  # the driver's buffer is full: wait for room
        return n

    def _fd(self) -> int:
        if self.ser is None or not self.ser.is_open:
            raise serial.PortNotOpenError()
        return self.ser.fd


#: errnos that mean "not now" on a non-blocking tty (pyserial ignores the same ones).
_RETRY_ERRNOS = (errno.EAGAIN, errno.EALREADY, errno.EWOULDBLOCK, errno.EINPROGRESS, errno.EINTR)


def _read(fd: int, length: int) -> bytes:
    try:
        return os.read(fd, length)
    except OSError as e:
        if e.errno in _RETRY_ERRNOS:
            return b""
        raise serial.SerialException(f"read failed: {e}") from e


def open_port(name: str, baud: int, latency_timer_ms: float) -> Port:
    """Open a serial port (or pty) at baud; one-line errors for a missing or busy port."""
    port = Port(name)
    port.latency_timer_ms = latency_timer_ms
    try:
        port.baudrate = baud
        if not port.setBaudRate(baud):
            raise HardwareError(f"baud {baud} not supported by the port driver (expected 1000000)")
    except serial.SerialException as e:
        msg = str(e)
        if "lock" in msg.lower() or "busy" in msg.lower() or "Errno 16" in msg:
            raise HardwareError(f"port {name} is busy: another process holds it (close it, or start a second `rexarm bus serve`)") from e
        if "No such file" in msg or "Errno 2" in msg:
            raise HardwareError(
                f"port {name} not found (expected the arm's adapter, /dev/ttyACM0 for a USB2AX or "
                f"/dev/ttyUSB0 for a U2D2, or the pty printed by `rexarm bus serve`)"
            ) from e
        if "Inappropriate ioctl" in msg or "Errno 25" in msg or "(25," in msg:
            raise HardwareError(f"port {name} is not a serial device (expected a tty: the arm's USB adapter or a `rexarm bus serve` pty)") from e
        raise HardwareError(f"cannot open port {name}: {msg}") from e
    return port


class WallClock:
    """Real hardware: monotonic time; waiting sleeps."""

    kind = "wall clock"

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def advance(self, dt: float, interrupt: threading.Event | None = None) -> None:
        """Sleep dt; return early when `interrupt` is set (an E-stop does not wait out the cycle)."""
        end = time.monotonic() + dt
        while (left := end - time.monotonic()) > 0:
            if interrupt is None:
                time.sleep(left)
            elif interrupt.wait(left):
                return


class BusClock:
    """The virtual bus's clock device: time is the twin's, waiting steps the twin (lockstep)."""

    kind = "lockstep with the virtual bus"

    def __init__(self, bridge: Bridge) -> None:
        self._bridge = bridge
        self._t = self._read()
        self._written = False

    def _read(self) -> float:
        adr, n = CLOCK_REGS["sim_time_us"]
        return int.from_bytes(bytes(self._bridge.read2(CLOCK_ID, adr, n, "clock")), "little") / 1e6

    def now(self) -> float:
        return self._t

    def advance(self, dt: float, interrupt: threading.Event | None = None) -> None:
        if not self._written:  # `bus serve` runs on the wall clock until this first write
            self._t = max(self._t, self._read())
            self._written = True
        target = self._t + dt
        adr, n = CLOCK_REGS["target_time_us"]
        self._bridge.write2(CLOCK_ID, adr, round(target * 1e6).to_bytes(n, "little"), "clock", timeout_ms=2000)
        self._t = target
