"""``dome firmware flash`` at the pyusb boundary: a backend that is an STM32F405 DFU bootloader.

:class:`Stm32Bootloader` is a ``usb.backend.IBackend``: pyusb enumerates it,
reads its descriptors and string descriptors and sends it control transfers,
exactly as it does a libusb device.  It implements ST's DfuSe state machine
as AN3156 describes it (DNLOAD of block 0 = command, GETSTATUS executes and
reports dfuDNBUSY then dfuDNLOAD-IDLE, block n >= 2 moves wTransferSize bytes
from the address pointer, UPLOAD from dfuIDLE, a zero-length DNLOAD
manifests and the device leaves the bus) and the flash as NOR flash: erase
sets a whole sector to 0xFF, programming can only clear bits.  A worn cell
is a bit stuck at 0.  The real bootloader is verified only on hardware
(docs/hardware-backends.md).
"""

from __future__ import annotations

import errno
from types import SimpleNamespace

import pytest
import usb.backend
import usb.core

from dome_host.errors import UsageError
from dome_host.mcu.dfu import FLASH_BASE, DfuError, DfuSeDevice, flash_image, parse_layout

LAYOUT = "@Internal Flash  /0x08000000/04*016Kg,01*064Kg,07*128Kg"
OPTION_BYTES = "@Option Bytes  /0x1FFFC000/01*016 e"
FLASH_BYTES = 1 << 20
TRANSFER_SIZE = 2048
STRINGS = {1: "STMicroelectronics", 2: "STM32  BOOTLOADER", 3: "FACEDOME0001", 4: LAYOUT, 5: OPTION_BYTES}
DFU_FUNCTIONAL = bytes([9, 0x21, 0x0B, 0xFF, 0x00]) + TRANSFER_SIZE.to_bytes(2, "little") + bytes([0x1A, 0x01])


def _stall() -> usb.core.USBError:
    return usb.core.USBError("Pipe error", errno=errno.EPIPE)


class Stm32Bootloader(usb.backend.IBackend):
    """The STM32F405 system bootloader on USB, or (``in_dfu=False``) the controller's own firmware."""

    def __init__(self, in_dfu: bool = True, stuck_bits: dict[int, int] | None = None):
        self.in_dfu = in_dfu
        self.flash = bytearray(b"\xff" * FLASH_BYTES)
        self.stuck_bits = dict(stuck_bits or {})          # offset -> bits stuck at 0
        _, self.sectors = parse_layout(LAYOUT)
        self.state, self.status, self.pointer = 2, 0, FLASH_BASE
        self.pending = None
        self.busy_reported = False
        self.erased: list[int] = []
        self.manifested_at: int | None = None
        self.gone = False
        self.requests: list[tuple[int, int, int]] = []

    # -- descriptors ------------------------------------------------------------------------

    def enumerate_devices(self):
        yield "dev0"

    def get_device_descriptor(self, dev):
        vid, pid = (0x0483, 0xDF11) if self.in_dfu else (0x1209, 0x0001)
        return SimpleNamespace(bLength=18, bDescriptorType=1, bcdUSB=0x0200, bDeviceClass=0, bDeviceSubClass=0,
                               bDeviceProtocol=0, bMaxPacketSize0=64, idVendor=vid, idProduct=pid, bcdDevice=0x2200,
                               iManufacturer=1, iProduct=2, iSerialNumber=3, bNumConfigurations=1, address=7, bus=1,
                               port_number=2, port_numbers=(2,), speed=2)

    def get_configuration_descriptor(self, dev, config):
        if config != 0:
            raise IndexError(config)
        return SimpleNamespace(bLength=9, bDescriptorType=2, wTotalLength=36, bNumInterfaces=1,
                               bConfigurationValue=1, iConfiguration=0, bmAttributes=0xC0, bMaxPower=50,
                               extra_descriptors=[])

    def get_interface_descriptor(self, dev, intf, alt, config):
        if intf != 0 or alt > 1:
            raise IndexError((intf, alt))
        return SimpleNamespace(bLength=9, bDescriptorType=4, bInterfaceNumber=0, bAlternateSetting=alt,
                               bNumEndpoints=0, bInterfaceClass=0xFE, bInterfaceSubClass=1, bInterfaceProtocol=2,
                               iInterface=4 + alt, extra_descriptors=list(DFU_FUNCTIONAL))

    def get_endpoint_descriptor(self, dev, ep, intf, alt, config):
        raise IndexError(ep)

    def open_device(self, dev):
        if self.gone:
            raise usb.core.USBError("No such device", errno=errno.ENODEV)
        return "handle0"

    def close_device(self, dev_handle):
        pass

    def set_configuration(self, dev_handle, config_value):
        pass

    def get_configuration(self, dev_handle):
        return 1

    def set_interface_altsetting(self, dev_handle, intf, altsetting):
        self.alt = altsetting

    def claim_interface(self, dev_handle, intf):
        pass

    def release_interface(self, dev_handle, intf):
        pass

    # -- control transfers ------------------------------------------------------------------

    def ctrl_transfer(self, dev_handle, bmRequestType, bRequest, wValue, wIndex, data, timeout):
        if self.gone:
            raise usb.core.USBError("No such device", errno=errno.ENODEV)
        self.requests.append((bmRequestType, bRequest, wValue))
        if bmRequestType == 0x80 and bRequest == 6 and wValue >> 8 == 3:
            return self._string(wValue & 0xFF, data)
        if not self.in_dfu:
            raise _stall()
        if bmRequestType == 0x21:
            return self._out(bRequest, wValue, bytes(data))
        if bmRequestType == 0xA1:
            return self._in(bRequest, wValue, data)
        raise _stall()

    def _string(self, index: int, buf) -> int:
        body = b"\x09\x04" if index == 0 else STRINGS[index].encode("utf-16-le")
        raw = bytes([2 + len(body), 3]) + body
        n = min(len(buf), len(raw))
        buf[:n] = type(buf)(buf.typecode, raw[:n])
        return n

    def _out(self, request: int, block: int, data: bytes) -> int:
        if request == 4:                                  # CLRSTATUS
            self.state, self.status = 2, 0
        elif request == 6:                                # ABORT
            if self.state not in (2, 5, 9):
                raise _stall()
            self.state = 2
        elif request == 1:                                # DNLOAD
            if self.state not in (2, 5):
                raise _stall()
            if block == 0 and not data:
                raise _stall()
            self.pending = (block, data)
            self.state, self.busy_reported = 3, False     # dfuDNLOAD-SYNC
        else:
            raise _stall()
        return len(data)

    def _in(self, request: int, block: int, buf) -> int:
        if request == 3:                                  # GETSTATUS
            if self.state == 3:
                manifest = self.pending[0] != 0 and not self.pending[1]
                if not self.busy_reported and not manifest:
                    self.busy_reported = True
                    return self._status_reply(buf, state=4, poll_ms=1)       # dfuDNBUSY
                self._execute()
            if self.state == 7:                           # manifesting: the chip resets off the bus
                self.gone = True
            return self._status_reply(buf, state=self.state, poll_ms=0)
        if request == 2:                                  # UPLOAD
            if self.state not in (2, 9) or block < 2:
                raise _stall()
            start = self.pointer - FLASH_BASE + (block - 2) * TRANSFER_SIZE
            chunk = self.flash[start:start + min(len(buf), TRANSFER_SIZE)]
            buf[:len(chunk)] = type(buf)(buf.typecode, bytes(chunk))
            self.state = 9
            return len(chunk)
        raise _stall()

    def _status_reply(self, buf, state: int, poll_ms: int) -> int:
        raw = bytes([self.status]) + poll_ms.to_bytes(3, "little") + bytes([state, 0])
        buf[:6] = type(buf)(buf.typecode, raw)
        return 6

    def _fail(self, status: int) -> None:
        self.state, self.status = 10, status

    def _execute(self) -> None:
        block, data = self.pending
        self.pending, self.state = None, 5
        if block == 0:
            command, address = data[0], int.from_bytes(data[1:5], "little")
            if not FLASH_BASE <= address <= FLASH_BASE + FLASH_BYTES:
                return self._fail(8)                      # errADDRESS
            if command == 0x21:
                self.pointer = address
            elif command == 0x41:
                sector = next((s for s in self.sectors if s.address == address), None)
                if sector is None:
                    return self._fail(8)
                lo = sector.address - FLASH_BASE
                self.flash[lo:lo + sector.size] = b"\xff" * sector.size
                self._apply_stuck(lo, sector.size)
                self.erased.append(address)
            else:
                return self._fail(11)
        elif not data:                                    # zero-length DNLOAD: manifest
            self.manifested_at, self.state = self.pointer, 7
        else:
            start = self.pointer - FLASH_BASE + (block - 2) * TRANSFER_SIZE
            if start + len(data) > FLASH_BYTES:
                return self._fail(8)
            for i, b in enumerate(data):                  # NOR flash: programming only clears bits
                self.flash[start + i] &= b
            self._apply_stuck(start, len(data))

    def _apply_stuck(self, start: int, n: int) -> None:
        for offset, mask in self.stuck_bits.items():
            if start <= offset < start + n:
                self.flash[offset] &= ~mask & 0xFF


def image(n_bytes: int, seed: int = 3) -> bytes:
    """A pseudo-random image: every bit pattern, so a stuck bit shows."""
    x, out = seed, bytearray()
    for _ in range(n_bytes):
        x = (1103515245 * x + 12345) & 0x7FFFFFFF
        out.append(x >> 16 & 0xFF)
    return bytes(out)


def test_the_layout_string_is_the_f405_flash():
    base, sectors = parse_layout(LAYOUT)
    assert base == FLASH_BASE and len(sectors) == 12
    assert sum(s.size for s in sectors) == FLASH_BYTES
    assert [s.size // 1024 for s in sectors[:6]] == [16, 16, 16, 16, 64, 128]
    assert all(s.readable and s.erasable and s.writable for s in sectors)


def test_an_image_is_erased_written_read_back_and_started():
    chip = Stm32Bootloader()
    chip.flash[0:4] = b"\x00\x00\x00\x00"                 # an old image: must be erased first
    firmware = image(40_000)                              # 40 kB: sectors 0..2 (16 kB each)
    result = flash_image(DfuSeDevice.find(backend=chip), firmware)
    assert chip.erased == [0x0800_0000, 0x0800_4000, 0x0800_8000]
    assert bytes(chip.flash[:len(firmware)]) == firmware
    assert chip.flash[len(firmware):0xC000] == b"\xff" * (0xC000 - len(firmware))
    assert chip.manifested_at == FLASH_BASE and chip.gone
    assert result.n_bytes == 40_000 and result.sectors_erased == 3
    uploads = [r for r in chip.requests if r[:2] == (0xA1, 2)]
    assert [w for _, _, w in uploads] == list(range(2, 2 + 20))      # 40000 / 2048 -> 20 blocks


def test_a_worn_bit_fails_the_verify_and_leaves_the_chip_in_dfu_mode():
    firmware = image(5_000)
    offset = next(i for i, b in enumerate(firmware) if b & 0x10 and i > 3000)
    chip = Stm32Bootloader(stuck_bits={offset: 0x10})
    with pytest.raises(DfuError, match=f"verify failed: byte {offset:#x}") as err:
        flash_image(DfuSeDevice.find(backend=chip), firmware)
    assert f"{FLASH_BASE + offset:#010x}" in err.value.message and "left in DFU mode" in err.value.message
    assert "worn" in err.value.hint
    assert chip.manifested_at is None and not chip.gone


def test_a_controller_running_its_firmware_is_not_in_dfu_mode():
    with pytest.raises(DfuError, match="running its firmware") as err:
        DfuSeDevice.find(backend=Stm32Bootloader(in_dfu=False))
    assert "BOOT0" in err.value.hint


def test_no_device_at_all_says_so():
    class Empty(Stm32Bootloader):
        def enumerate_devices(self):
            return iter(())
    with pytest.raises(DfuError, match="no USB device 0483:df11 is connected"):
        DfuSeDevice.find(backend=Empty())


def test_an_image_too_large_for_the_flash_is_refused_before_anything_is_erased():
    chip = Stm32Bootloader()
    device = DfuSeDevice.find(backend=chip)
    with pytest.raises(UsageError, match=r"1048577 bytes at 0x08000000: the flash holds 1048576 bytes"):
        flash_image(device, b"\x00" * (FLASH_BYTES + 1))
    assert chip.erased == [] and chip.flash == bytearray(b"\xff" * FLASH_BYTES)


def test_an_elf_file_is_refused_with_the_bin_named():
    with pytest.raises(UsageError, match="ELF") as err:
        flash_image(DfuSeDevice.find(backend=Stm32Bootloader()), b"\x7fELF" + bytes(100))
    assert "facedome-fw.bin" in err.value.hint


def test_a_bootloader_error_is_cleared_and_reported():
    chip = Stm32Bootloader()
    device = DfuSeDevice.find(backend=chip)
    with pytest.raises(DfuError, match="the address is outside the memory"):
        device.erase(0x0810_0000 + 0x4000)                # past the end of flash
    assert chip.state == 2 and chip.status == 0           # CLRSTATUS brought it back to dfuIDLE
    device.erase(FLASH_BASE)                              # and it works again
    assert chip.erased == [FLASH_BASE]


def test_a_stale_error_state_from_a_previous_tool_is_cleared_first():
    chip = Stm32Bootloader()
    chip.state, chip.status = 10, 6                       # dfuERROR, errPROG left behind
    flash_image(DfuSeDevice.find(backend=chip), image(100))
    assert bytes(chip.flash[:100]) == image(100)


def test_dome_firmware_flash_writes_the_image_then_checks_the_running_schema(tmp_path, monkeypatch, capsys):
    """The command end to end: the bootloader backend takes the image, then the native firmware
    (standing in for the restarted controller) answers identify on the link given."""
    import os
    import pathlib
    import signal
    import subprocess

    from dome_host.cli import main

    firmware = pathlib.Path(os.environ.get("FACEDOME_FIRMWARE", ""))
    if not firmware.is_file():
        pytest.skip("needs the native firmware (make firmware; FACEDOME_FIRMWARE)")
    chip = Stm32Bootloader()
    monkeypatch.setattr(DfuSeDevice, "find", classmethod(lambda cls, **kw: cls(usb.core.find(
        idVendor=0x0483, idProduct=0xDF11, backend=chip))))
    bin_path = tmp_path / "facedome-fw.bin"
    bin_path.write_bytes(image(9_524))
    proc = subprocess.Popen([str(firmware), "--link", str(tmp_path / "mcu.link")], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith("link: /dev/pts/")
        rc = main(["firmware", "flash", "--image", str(bin_path), "--link", str(tmp_path / "mcu.link")])
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=5)
    out = capsys.readouterr().out
    assert rc == 0, out
    assert bytes(chip.flash[:9_524]) == image(9_524) and chip.manifested_at == FLASH_BASE
    assert "written and verified: 9524 bytes, 1 sector erased" in out
    assert "the controller runs schema" in out and "as this host" in out


def test_dome_firmware_flash_without_an_image_says_how_to_build_one(tmp_path, capsys):
    from dome_host.cli import main

    assert main(["firmware", "flash", "--image", str(tmp_path / "none.bin")]) == 2
    assert "build it with make firmware" in capsys.readouterr().err
