"""What a SimTwo script reads and drives outside the physics: the keyboard, the serial
port, the Modbus server's bits, the robot camera's pixels, and CloseSimTwo.

Headless, keys are held as `keys` says (a timeline: from each time, the keys named then),
the serial port is whatever object `serial` is (``read() -> bytes``, ``write(bytes)``; None:
reads are empty, with one warning), and Modbus coils and inputs are bits in memory (no TCP
server).
"""

from __future__ import annotations

import bisect
import logging
from typing import Protocol

import numpy as np

from sim.api.base import APIBase
from sim.api.records import TRGBAColor

log = logging.getLogger("simtwo.script")


class SerialPort(Protocol):
    """A byte stream for ReadComPort / WriteComPort."""

    def read(self) -> bytes: ...

    def write(self, data: bytes) -> None: ...


class DevicesAPI(APIBase):
    """Keyboard, serial port, Modbus bits, camera pixels, CloseSimTwo."""

    def _setup_devices(self) -> None:
        self.key_times: list[float] = []  # sorted start times (s)
        self.key_sets: list[frozenset[int]] = []  # the virtual-key codes held from then on
        self.serial: SerialPort | None = None
        self.serial_out = bytearray()
        self._serial_warned = False
        self.coils: dict[int, bool] = {}
        self.inputs: dict[int, bool] = {}
        self.closed = False
        self._frame: tuple[float, np.ndarray] | None = None

    def hold_keys(self, timeline: list[tuple[float, frozenset[int]]]) -> None:
        """Keys held over simulated time: each (t s, codes) holds those codes from t on."""
        timeline = sorted(timeline, key=lambda item: item[0])
        self.key_times = [t for t, _ in timeline]
        self.key_sets = [codes for _, codes in timeline]

    def KeyPressed(self, k: int) -> bool:
        """Whether virtual key `k` (VK_*) is held now."""
        at = bisect.bisect_right(self.key_times, self.time + 1e-9) - 1
        return at >= 0 and k in self.key_sets[at]

    def ReadComPort(self) -> str:
        """Every byte the serial port received since the last call ('' with no port)."""
        if self.serial is None:
            if not self._serial_warned:
                log.warning("the script reads a serial port but none is bound "
                            "(pascal run --serial): reads are empty")  # fmt: skip
                self._serial_warned = True
            return ""
        return self.serial.read().decode("latin-1")

    def WriteComPort(self, s: str) -> None:
        """Send `s`'s bytes out of the serial port (kept in `serial_out` too)."""
        data = s.encode("latin-1", "replace")
        self.serial_out += data
        if self.serial is not None:
            self.serial.write(data)

    def getModbusCoil(self, bit_addr: int) -> bool:
        """A Modbus coil (False until set)."""
        return self.coils.get(bit_addr, False)

    def setModbusCoil(self, bit_addr: int, new_state: bool) -> None:
        """Set a Modbus coil."""
        self.coils[bit_addr] = bool(new_state)

    def getModbusInput(self, bit_addr: int) -> bool:
        """A Modbus discrete input (False until set)."""
        return self.inputs.get(bit_addr, False)

    def setModbusInput(self, bit_addr: int, new_state: bool) -> None:
        """Set a Modbus discrete input."""
        self.inputs[bit_addr] = bool(new_state)

    def GetCameraPixel(self, X: int, Y: int) -> TRGBAColor:
        """The robot camera's pixel (X right, Y down from the top-left, at the world's render
        size), rendered once per simulated instant; black outside the image."""
        if self._frame is None or self._frame[0] != self.time:
            self._frame = (self.time, self.world.render())
        image = self._frame[1]
        if not (0 <= Y < image.shape[0] and 0 <= X < image.shape[1]):
            return TRGBAColor(0, 0, 0, 255)
        r, g, b = (int(v) for v in image[Y, X, :3])
        return TRGBAColor(r, g, b, 255)

    def CloseSimTwo(self) -> None:
        """End the run after this call."""
        self.closed = True
