"""Names for the numbers the generated dictionary declares: controller state, reset cause, pump state.

The dictionary (``protocol/dictionary.py``) is generated from
``firmware/protocol/commands.toml`` and maps each number to its name; these
enums are built from those maps, so the host never spells a state as a bare
number and cannot drift from the firmware.
"""

from __future__ import annotations

from enum import IntEnum

from dome_host.protocol.dictionary import CONSTANTS, PUMP_STATES, RESET_CAUSES, STATES


def _names(table: dict) -> dict[str, int]:
    return {(v[0] if isinstance(v, tuple) else v).upper(): k for k, v in table.items()}


ControllerState = IntEnum("ControllerState", _names(STATES))
ControllerState.__doc__ = "The sequencer's state in a ``status`` reply (``STATES``)."
ResetCause = IntEnum("ResetCause", _names(RESET_CAUSES))
PumpState = IntEnum("PumpState", _names(PUMP_STATES))

N_LEDS = CONSTANTS["n_leds"]              # LED channels 0 .. N_LEDS - 1
N_TRIGGERS = CONSTANTS["n_triggers"]      # trigger lines 0 .. N_TRIGGERS - 1
NO_LED = CONSTANTS["no_led"]              # the "no LED lit" channel of a dark step and of status.led
