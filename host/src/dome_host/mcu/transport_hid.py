"""The controller link over USB HID (hidapi): one frame per 64-byte report.

:class:`HidPort` is a byte-stream port with ``read``/``write``/``close``
and ``in_waiting``, as :class:`~dome_host.mcu.link.McuLink` wants: writes
are cut into whole frames, each sent as one output report (report id 0,
the frame, zero padding); each input report carries one frame, whose len
byte says where the padding starts.  Frames are at most 64 bytes
(``max_frame_bytes``) precisely so that one fits one report.

Verified only at the library boundary, against a fake ``hid.device``: no
HID device exists where the tests run, and the stm32f4 port has no USB
stack yet (docs/firmware.md, "Verified only on hardware").
"""

from __future__ import annotations

from dome_host.errors import HardwareError
from dome_host.mcu._packets import PacketPort, frame_length
from dome_host.protocol.dictionary import CONSTANTS

REPORT_BYTES = CONSTANTS["max_frame_bytes"]
REPORT_ID = 0
USB_VID = CONSTANTS["usb_vid"]
USB_PID = CONSTANTS["usb_pid"]


class HidPort(PacketPort):
    """A byte stream over HID reports.  ``device`` is an open ``hid.device``."""

    def __init__(self, device, timeout_s: float = 0.05, name: str = "hid"):
        self.device = device
        self.timeout_ms = max(1, int(timeout_s * 1000))
        super().__init__(name)
        self.reports_in = self.reports_out = 0

    @classmethod
    def open(cls, vid: int = USB_VID, pid: int = USB_PID, serial: str | None = None,
             path: bytes | None = None, timeout_s: float = 0.05) -> "HidPort":
        import hid  # hidapi; imported here so the fake-device tests need no library state

        dev = hid.device()
        try:
            if path is not None:
                dev.open_path(path)
            else:
                dev.open(vid, pid, serial)
        except (OSError, IOError) as e:
            where = path.decode(errors="replace") if path else f"{vid:04x}:{pid:04x}"
            raise HardwareError(f"cannot open the controller's USB HID interface {where}: {e}",
                                hint="is the controller plugged in, and may this user open "
                                     "/dev/hidraw* (udev rule)?") from e
        return cls(dev, timeout_s, name=f"hid:{vid:04x}:{pid:04x}")

    # ---- the Port protocol

    def write(self, data: bytes) -> int:
        for frame in self._cutter.feed(bytes(data)):
            report = bytes([REPORT_ID]) + frame + bytes(REPORT_BYTES - len(frame))
            n = self.device.write(report)
            if n is not None and n < 0:
                raise HardwareError(f"{self.name}: HID write failed",
                                    hint="the controller was unplugged?")
            self.reports_out += 1
        return len(data)

    def close(self) -> None:
        self.device.close()

    # ----

    def _pull(self) -> None:
        # hidapi's read() without a timeout blocks: always give one.
        report = self.device.read(REPORT_BYTES, max(1, self.timeout_ms))
        if not report:
            return
        report = bytes(report)
        self.reports_in += 1
        n = frame_length(report)
        if n:
            self._rx += report[:n]
