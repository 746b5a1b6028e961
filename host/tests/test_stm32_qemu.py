"""The stm32f4 image in qemu's netduinoplus2 (STM32F405): boot it, open
its USART1 pty with pyserial, identify and read the clock through McuLink.

The image is build/stm32/stm32f4/facedome-fw-qemu.elf (or
$FACEDOME_STM32_ELF); if it is missing but the toolchain is installed,
the test builds it.  It skips only when qemu-system-arm or
arm-none-eabi-gcc is absent."""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import subprocess
import time

import pytest

from dome_host.mcu import McuLink
from dome_host.protocol.dictionary import SCHEMA_HASH

ROOT = pathlib.Path(__file__).resolve().parents[2]
BUILD = ROOT / "build" / "stm32"
ELF = pathlib.Path(os.environ.get("FACEDOME_STM32_ELF", BUILD / "stm32f4" / "facedome-fw-qemu.elf"))
QEMU = shutil.which("qemu-system-arm")
GCC = shutil.which("arm-none-eabi-gcc")

pytestmark = pytest.mark.skipif(
    QEMU is None or (GCC is None and not ELF.is_file()),
    reason="needs qemu-system-arm and arm-none-eabi-gcc "
           "(apt-get install qemu-system-arm gcc-arm-none-eabi libnewlib-arm-none-eabi)")


def build_image() -> pathlib.Path:
    if ELF.is_file():
        return ELF
    subprocess.run(["cmake", "-S", str(ROOT / "firmware"), "-B", str(BUILD), "-DFACEDOME_PORT=stm32f4",
                    "-DCMAKE_BUILD_TYPE=MinSizeRel",
                    f"-DCMAKE_TOOLCHAIN_FILE={ROOT / 'firmware' / 'cmake' / 'arm-none-eabi.cmake'}"],
                   check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(BUILD)], check=True, capture_output=True)
    return ELF


@pytest.fixture
def qemu():
    elf = build_image()
    proc = subprocess.Popen([QEMU, "-M", "netduinoplus2", "-nographic", "-monitor", "none",
                             "-serial", "pty", "-kernel", str(elf)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            text=True)
    line = proc.stdout.readline()           # "char device redirected to /dev/pts/N (label serial0)"
    m = re.search(r"/dev/pts/\d+", line)
    assert m, f"qemu did not print its pty: {line!r}"
    yield m.group(0)
    proc.terminate()
    proc.wait(timeout=5)


def test_identify_and_clock_in_qemu(qemu):
    link = McuLink.open_serial(qemu)
    try:
        ident = link.identify()
        assert ident.schema_hash == SCHEMA_HASH
        assert ident.n_leds == 150 and ident.tick_hz == 1_000_000
        assert ident.reset_cause == "unknown"     # qemu's RCC_CSR reads as zero
        t0, a = time.monotonic(), link.call("get_clock")["tick"]
        time.sleep(0.3)
        b, t1 = link.call("get_clock")["tick"], time.monotonic()
        # SysTick at 168 MHz in qemu's virtual clock: ~1 tick per us of host time.
        assert 0.5e6 < (b - a) / (t1 - t0) < 1.5e6
        st = link.status()
        assert st["state"] == 0 and st["rx_errors"] == 0
        assert link.call("pump_status")["vent_open"] == 1
        # No simulation commands on a real target.
        with pytest.raises(Exception, match="does not know"):
            link.call("sim_leak", leak_permille=1)
    finally:
        link.close()
