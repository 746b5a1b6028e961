"""The firmware's hard limits (issue 17), probed through McuLink on a pty.

Each test starts the real native firmware (build/firmware/native/facedome-fw
or $FACEDOME_FIRMWARE) and talks to it as the host does.  On the firmware
before issue 17 these fail: one 0x40 noise byte made the next identify fail
after 8 tries, a 250,000 us step was accepted, and heartbeat(1000) after
heartbeat(500) lengthened the watchdog.  (The 0x10 case passed there too,
after three tries, by the re-scan at a bad CRC; it guards the idle gap.)
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess

import pytest

from dome_host.errors import HardwareError
from dome_host.mcu import McuLink
from dome_host.protocol.dictionary import CONSTANTS

FIRMWARE = pathlib.Path(os.environ.get("FACEDOME_FIRMWARE",
                                       "/work/main/build/firmware/native/facedome-fw"))

pytestmark = pytest.mark.skipif(
    not FIRMWARE.is_file(),
    reason=f"native firmware not built at {FIRMWARE} (run: make firmware, or set FACEDOME_FIRMWARE)")

MAX_LED_ON_US = CONSTANTS["max_led_on_us"]


@pytest.fixture
def link(tmp_path):
    link_path = tmp_path / "mcu.link"
    proc = subprocess.Popen([str(FIRMWARE), "--link", str(link_path)], stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.startswith("link: /dev/pts/"), line
    lk = McuLink.open_serial(str(link_path))
    yield lk
    lk.close()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0


@pytest.mark.parametrize("noise", [b"\x40", b"\x10"], ids=["0x40", "0x10"])
def test_one_noise_byte_does_not_break_identify(link, noise):
    # 0x40 is longer than any command frame: noise at once.  0x10 is a
    # plausible length: the frame it starts is dropped at the idle gap,
    # before the host's first retransmission (25 ms later).
    link.port.write(noise)
    ident = link.identify()
    assert ident.n_leds == CONSTANTS["n_leds"]
    assert link.status()["rx_errors"] >= 1


def test_step_reaching_the_on_time_limit_is_refused(link):
    link.identify()
    # Straight to the firmware: the host's own plan check must not be what refuses it.
    with pytest.raises(HardwareError, match="reaches the firmware's maximum LED on-time"):
        link.call("plan_step", index=0, led=3, level=9, settle_us=0, exposure_us=MAX_LED_ON_US,
                  period_us=MAX_LED_ON_US + 50_000, trigger_mask=1)
    assert link.status()["n_steps"] == 0
    link.call("plan_step", index=0, led=3, level=9, settle_us=0, exposure_us=MAX_LED_ON_US - 1,
              period_us=MAX_LED_ON_US + 50_000, trigger_mask=1)
    assert link.status()["n_steps"] == 1


def test_armed_heartbeat_timeout_only_shortens(link):
    link.identify()
    link.call("heartbeat", timeout_ms=500)
    with pytest.raises(HardwareError, match="can only be shortened"):
        link.call("heartbeat", timeout_ms=1000)
    assert link.status()["heartbeat_timeout_ms"] == 500
    link.call("heartbeat", timeout_ms=300)
    assert link.status()["heartbeat_timeout_ms"] == 300
