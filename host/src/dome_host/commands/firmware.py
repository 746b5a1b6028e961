"""``dome firmware flash``: write the controller's STM32F4 image over USB DFU, verify it, check what runs.

The image (``build/stm32/stm32f4/facedome-fw.bin``, from ``make firmware``)
goes through the chip's built-in DfuSe bootloader (:mod:`dome_host.mcu.dfu`):
erased, written, read back and compared, then started.  With ``--link`` or
``--rig-config`` the command then opens the controller's link and checks
that the firmware now running speaks this host's protocol schema.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from dome_host.errors import ProtocolMismatch, UsageError
from dome_host.mcu.dfu import FLASH_BASE, DfuSeDevice, flash_image
from dome_host.protocol.dictionary import SCHEMA_HASH

DEFAULT_IMAGE = Path("build") / "stm32" / "stm32f4" / "facedome-fw.bin"
# After manifestation the chip resets and USB re-enumerates the controller.
REBOOT_PATIENCE_S = 10.0


def register(nouns) -> None:
    parser = nouns.add_parser("firmware", help="flash the controller's firmware over USB DFU")
    verbs = parser.add_subparsers(dest="verb", metavar="VERB")
    verbs.required = True
    flash = verbs.add_parser("flash", help="write, verify and start the STM32F4 image (controller in DFU mode)")
    flash.add_argument("--image", type=Path, default=Path(os.environ.get("FACEDOME_STM32_BIN", DEFAULT_IMAGE)),
                       help=f"the flash image (default $FACEDOME_STM32_BIN or {DEFAULT_IMAGE})")
    where = flash.add_mutually_exclusive_group()
    where.add_argument("--link", metavar="DEVICE", help="the controller's serial port, to check the schema after")
    where.add_argument("--rig-config", type=Path, metavar="FILE", help="the lab rig config whose controller to check")
    flash.set_defaults(handler=firmware_flash)


def _progress(stage: str, done: int, total: int) -> None:
    if done == total or done % (64 * 1024) < 2048:
        print(f"\r{stage} {done}/{total} bytes", end="\n" if done == total else "", file=sys.stderr, flush=True)


def _running_schema(args):
    """The schema hash of the firmware now running, or None when no link was given."""
    from dome_host.rigs.lab import identify, open_link
    from dome_host.rigs.lab_config import ControllerConfig, load_lab_config

    if args.rig_config is not None:
        controller = load_lab_config(args.rig_config).controller
    elif args.link:
        controller = ControllerConfig("serial", device=args.link)
    else:
        return None
    with open_link(controller) as link:
        try:
            return identify(link, REBOOT_PATIENCE_S).schema_hash
        except ProtocolMismatch as err:
            raise ProtocolMismatch(f"the flashed firmware does not speak this host's protocol: {err.message}",
                                   hint=f"the image {args.image} was built from another checkout: "
                                        "make firmware here, then flash again") from err


def firmware_flash(args) -> dict:
    path = args.image
    try:
        image = path.read_bytes()
    except OSError as exc:
        raise UsageError(f"no firmware image at {path}: {exc.strerror or exc}",
                         hint="build it with make firmware, or give --image FILE") from exc
    device = DfuSeDevice.find()
    print(f"flashing {path} ({len(image)} bytes) to {device.memory_name.strip()} at {FLASH_BASE:#010x}")
    result = flash_image(device, image, progress=_progress)
    print(f"written and verified: {result.n_bytes} bytes, {result.sectors_erased} sector{'' if result.sectors_erased == 1 else 's'} erased, "
          f"write {result.write_s:.1f} s, verify {result.verify_s:.1f} s; the controller restarts")
    summary = {"ok": True, "image": str(path), "bytes": result.n_bytes, "sectors_erased": result.sectors_erased,
               "write_s": result.write_s, "verify_s": result.verify_s, "schema_checked": False}
    running = _running_schema(args)
    if running is None:
        print("schema not checked: give --link DEVICE or --rig-config FILE to check what now runs")
        return summary
    print(f"the controller runs schema {running:08x}, as this host")
    return {**summary, "schema_checked": True, "schema_hash": f"{running:08x}"}
