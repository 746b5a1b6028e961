"""Flash the controller through the STM32F4's built-in USB DFU bootloader (ST's DfuSe), with pyusb.

The STM32F405's system memory holds a USB DFU bootloader (ST AN3156): with
BOOT0 held high at reset, the chip enumerates as USB 0483:df11, "STM32
BOOTLOADER", alternate setting 0 being the internal flash at 0x08000000.
It speaks DFU 1.1 (DNLOAD, UPLOAD, GETSTATUS, CLRSTATUS, ABORT) with ST's
DfuSe extensions: a DNLOAD of block 0 carries a command, ``0x21`` + address
(set the address pointer) or ``0x41`` + address (erase the sector there);
a DNLOAD or UPLOAD of block n >= 2 moves ``wTransferSize`` bytes at
pointer + (n - 2) * wTransferSize; a zero-length DNLOAD after setting the
pointer leaves DFU mode and starts the code there (manifestation).

:func:`flash_image` checks the image against the flash layout the
bootloader names in its interface string
(``@Internal Flash  /0x08000000/04*016Kg,01*064Kg,07*128Kg``), erases the
sectors it covers, writes it, reads it back (UPLOAD) and compares, and only
then starts it.  The caller then checks what runs with ``identify``
(``dome firmware flash`` does).

Verified here only at the pyusb boundary, against a backend that emulates
the DfuSe state machine and NOR flash (host/tests/test_mcu_dfu.py); on
hardware only as described in docs/hardware-backends.md.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass

from dome_host.errors import HardwareError, UsageError
from dome_host.protocol.dictionary import CONSTANTS

ST_VID, ST_DFU_PID = 0x0483, 0xDF11
FLASH_BASE = 0x0800_0000
OUT, IN = 0x21, 0xA1                   # class request to the interface, host->device / device->host
DNLOAD, UPLOAD, GETSTATUS, CLRSTATUS, ABORT = 1, 2, 3, 4, 6
SET_ADDRESS, ERASE = 0x21, 0x41
DFU_FUNCTIONAL = 0x21                  # the DFU functional descriptor's type
TIMEOUT_MS = 5_000
# Erasing a 128 KiB sector takes 1-2 s (RM0090, t_ERASE128KB up to 4 s at x8):
# the bootloader says so in bwPollTimeout; this bounds the total wait.
BUSY_LIMIT_S = 10.0

STATES = {0: "appIDLE", 1: "appDETACH", 2: "dfuIDLE", 3: "dfuDNLOAD-SYNC", 4: "dfuDNBUSY",
          5: "dfuDNLOAD-IDLE", 6: "dfuMANIFEST-SYNC", 7: "dfuMANIFEST", 8: "dfuMANIFEST-WAIT-RESET",
          9: "dfuUPLOAD-IDLE", 10: "dfuERROR"}
DFU_IDLE, DNBUSY, DNLOAD_IDLE, MANIFEST, UPLOAD_IDLE, DFU_ERROR = 2, 4, 5, 7, 9, 10
STATUS_TEXT = {0: "ok", 1: "the file is not for this device", 2: "the file fails a vendor check",
               3: "the device cannot write the memory", 4: "the memory erase failed",
               5: "the erase check failed", 6: "programming the memory failed",
               7: "the programmed memory failed verification", 8: "the address is outside the memory",
               9: "a zero-length download came before the firmware was complete",
               10: "the device's firmware is corrupt", 11: "vendor-specific error",
               12: "unexpected USB reset", 13: "unexpected power-on reset", 14: "unknown error",
               15: "the device stalled an unexpected request"}
NOT_IN_DFU_HINT = ("put the controller in DFU mode: hold BOOT0 high (the board's BOOT0 jumper or button) "
                   "while pressing reset or plugging USB in; `lsusb` then lists 0483:df11 "
                   "\"STM Device in DFU Mode\"")


class DfuError(HardwareError):
    """The bootloader refused or failed a step; the flash may hold a partial image."""


@dataclass(frozen=True)
class Sector:
    address: int
    size: int
    readable: bool
    erasable: bool
    writable: bool


def parse_layout(text: str) -> tuple[int, tuple[Sector, ...]]:
    """DfuSe's memory string -> (base address, sectors).

    ``@Internal Flash  /0x08000000/04*016Kg,01*064Kg,07*128Kg``: groups of
    ``count*size`` with a unit (B, K, M) and a letter whose bits are
    readable (1), erasable (2), writable (4), 'a' being 1.
    """
    m = re.match(r"@[^/]*/0x([0-9A-Fa-f]+)/(.+)$", text.strip())
    if not m:
        raise DfuError(f"the bootloader's memory layout {text!r} is not a DfuSe layout",
                       hint="is this an STM32 system bootloader? check `dfu-util -l`")
    base = int(m.group(1), 16)
    sectors, address = [], base
    for group in m.group(2).split(","):
        g = re.match(r"\s*(\d+)\*(\d+)\s*([BKM ])([a-g])\s*$", group)
        if not g:
            raise DfuError(f"cannot read the layout group {group!r} of {text!r}")
        count, size = int(g.group(1)), int(g.group(2)) * {"B": 1, " ": 1, "K": 1024, "M": 1 << 20}[g.group(3)]
        bits = ord(g.group(4)) - ord("a") + 1
        for _ in range(count):
            sectors.append(Sector(address, size, bool(bits & 1), bool(bits & 2), bool(bits & 4)))
            address += size
    return base, tuple(sectors)


def _usb():
    try:
        import usb.core
        import usb.util
    except ImportError as exc:
        raise HardwareError(f"pyusb is not available: {exc}", hint="install pyusb and libusb-1.0") from exc
    return usb


class DfuSeDevice:
    """One STM32 bootloader, alternate setting ``alt`` of interface ``interface``."""

    def __init__(self, dev, interface: int = 0, alt: int = 0):
        usb = _usb()
        self.dev, self.interface, self.alt = dev, interface, alt
        try:
            dev.set_configuration()
            intf = dev.get_active_configuration()[(interface, alt)]
            dev.set_interface_altsetting(interface=interface, alternate_setting=alt)
            self.memory_name = usb.util.get_string(dev, intf.iInterface)
        except usb.core.USBError as exc:
            raise DfuError(f"the DFU device would not configure: {exc}",
                           hint="on Linux, a udev rule must give you the device (docs/hardware-backends.md)") from exc
        self.base, self.sectors = parse_layout(self.memory_name)
        self.transfer_size = self._transfer_size(intf)

    @classmethod
    def find(cls, backend=None, vid: int = ST_VID, pid: int = ST_DFU_PID) -> "DfuSeDevice":
        """The bootloader on the bus; says plainly when the controller is not in DFU mode."""
        usb = _usb()
        dev = usb.core.find(idVendor=vid, idProduct=pid, backend=backend)
        if dev is None:
            app = usb.core.find(idVendor=CONSTANTS["usb_vid"], idProduct=CONSTANTS["usb_pid"], backend=backend)
            where = (f"the controller is running its firmware (USB {CONSTANTS['usb_vid']:04x}:"
                     f"{CONSTANTS['usb_pid']:04x}), not the bootloader" if app is not None
                     else f"no USB device {vid:04x}:{pid:04x} is connected")
            raise DfuError(f"no controller in DFU mode: {where}", hint=NOT_IN_DFU_HINT)
        return cls(dev)

    @staticmethod
    def _transfer_size(intf) -> int:
        extra = bytes(intf.extra_descriptors or b"")
        i = 0
        while i + 1 < len(extra):
            length, kind = extra[i], extra[i + 1]
            if kind == DFU_FUNCTIONAL and length >= 7:
                return int.from_bytes(extra[i + 5:i + 7], "little")
            i += max(length, 1)
        raise DfuError("the DFU interface has no functional descriptor (no transfer size)")

    # -- requests ---------------------------------------------------------------------------

    def _ctrl(self, request_type: int, request: int, value: int, data_or_length):
        usb = _usb()
        try:
            return self.dev.ctrl_transfer(request_type, request, value, self.interface, data_or_length, TIMEOUT_MS)
        except usb.core.USBError as exc:
            raise DfuError(f"the bootloader stopped answering (request {request}): {exc}",
                           hint="replug the controller in DFU mode and flash again; "
                                "the old image may be partly erased, so do not run it") from exc

    def status(self) -> tuple[int, int, int]:
        """GETSTATUS: (bStatus, bwPollTimeout in ms, bState)."""
        r = bytes(self._ctrl(IN, GETSTATUS, 0, 6))
        return r[0], int.from_bytes(r[1:4], "little"), r[4]

    def to_idle(self) -> None:
        """From any state the bootloader leaves on its own (error, download, upload) back to dfuIDLE."""
        status, _, state = self.status()
        if state == DFU_ERROR:
            self._ctrl(OUT, CLRSTATUS, 0, b"")
        elif state in (DNLOAD_IDLE, UPLOAD_IDLE):
            self._ctrl(OUT, ABORT, 0, b"")
        status, _, state = self.status()
        if state != DFU_IDLE:
            raise DfuError(f"the bootloader is in state {STATES.get(state, state)}, not dfuIDLE",
                           hint="replug the controller in DFU mode")

    def _settle(self, what: str) -> None:
        """Poll GETSTATUS for as long as the bootloader asks, until it is done with ``what``."""
        deadline = time.monotonic() + BUSY_LIMIT_S
        while True:
            status, poll_ms, state = self.status()
            if status != 0 or state == DFU_ERROR:
                self._ctrl(OUT, CLRSTATUS, 0, b"")
                raise DfuError(f"the bootloader failed to {what}: {STATUS_TEXT.get(status, status)}",
                               hint="the flash may hold a partial image: flash again before running it")
            if state != DNBUSY:
                return
            if time.monotonic() > deadline:
                raise DfuError(f"the bootloader took over {BUSY_LIMIT_S:.0f} s to {what}")
            time.sleep(poll_ms / 1000)

    def _dnload(self, block: int, data: bytes, what: str) -> None:
        self._ctrl(OUT, DNLOAD, block, data)
        self._settle(what)

    def set_address(self, address: int) -> None:
        self._dnload(0, bytes([SET_ADDRESS]) + address.to_bytes(4, "little"), f"set the address {address:#010x}")

    def erase(self, address: int) -> None:
        self._dnload(0, bytes([ERASE]) + address.to_bytes(4, "little"), f"erase the sector at {address:#010x}")

    # -- memory -----------------------------------------------------------------------------

    def sectors_for(self, address: int, n_bytes: int) -> list[Sector]:
        end = address + n_bytes
        covered = [s for s in self.sectors if s.address < end and address < s.address + s.size]
        last = self.sectors[-1].address + self.sectors[-1].size if self.sectors else self.base
        if address < self.base or end > last:
            raise UsageError(f"the image is {n_bytes} bytes at {address:#010x}: the flash holds "
                             f"{last - address if address >= self.base else 0} bytes from there "
                             f"({self.base:#010x}..{last:#010x}, {self.memory_name.strip()})",
                             hint="this is not an image for this controller: build it with make firmware")
        unwritable = [s for s in covered if not (s.erasable and s.writable)]
        if unwritable:
            raise UsageError(f"the sector at {unwritable[0].address:#010x} cannot be erased and written")
        return covered

    def write(self, address: int, image: bytes, progress=None) -> None:
        self.to_idle()
        for sector in self.sectors_for(address, len(image)):
            self.erase(sector.address)
        self.set_address(address)
        n = self.transfer_size
        for i in range(0, len(image), n):
            self._dnload(2 + i // n, image[i:i + n], f"write block {i // n} at {address + i:#010x}")
            if progress:
                progress("write", i + len(image[i:i + n]), len(image))

    def read(self, address: int, n_bytes: int, progress=None) -> bytes:
        self.to_idle()
        self.set_address(address)
        self.to_idle()                   # UPLOAD starts from dfuIDLE; the pointer stays set
        out = bytearray()
        n = self.transfer_size
        block = 2
        while len(out) < n_bytes:
            want = min(n, n_bytes - len(out))
            chunk = bytes(self._ctrl(IN, UPLOAD, block, n))
            if not chunk:
                raise DfuError(f"the bootloader returned no data at {address + len(out):#010x}")
            out += chunk[:want]
            block += 1
            if progress:
                progress("verify", len(out), n_bytes)
        self.to_idle()
        return bytes(out)

    def leave(self, address: int) -> None:
        """Start the code at ``address``: set the pointer, then a zero-length DNLOAD (manifest)."""
        usb = _usb()
        self.to_idle()
        self.set_address(address)
        self._ctrl(OUT, DNLOAD, 2, b"")
        try:
            self.status()                # the bootloader resets into the image as it answers
        except DfuError:
            pass
        usb.util.dispose_resources(self.dev)


@dataclass(frozen=True)
class FlashResult:
    n_bytes: int
    address: int
    sectors_erased: int
    write_s: float
    verify_s: float


def flash_image(device: DfuSeDevice, image: bytes, address: int = FLASH_BASE, progress=None,
                start: bool = True) -> FlashResult:
    """Erase, write, read back and compare ``image``; then start it (unless ``start`` is False)."""
    if not image:
        raise UsageError("the firmware image is empty", hint="build it with make firmware")
    if image[:4] == b"\x7fELF":
        raise UsageError("this is an ELF file, not a flash image",
                         hint="give the .bin beside it (build/stm32/stm32f4/facedome-fw.bin)")
    sectors = device.sectors_for(address, len(image))
    t0 = time.monotonic()
    device.write(address, image, progress)
    t1 = time.monotonic()
    back = device.read(address, len(image), progress)
    t2 = time.monotonic()
    if back != image:
        at = next(i for i, (a, b) in enumerate(zip(back, image)) if a != b)
        raise DfuError(f"verify failed: byte {at:#x} (address {address + at:#010x}) reads {back[at]:#04x}, "
                       f"the image has {image[at]:#04x}; the controller was left in DFU mode",
                       hint="flash again; if it fails at the same address the flash sector is worn "
                            "or read-protected (RDP): see docs/hardware-backends.md")
    if start:
        device.leave(address)
    return FlashResult(len(image), address, len(sectors), round(t1 - t0, 3), round(t2 - t1, 3))
