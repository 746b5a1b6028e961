"""The host <-> controller protocol: generated dictionary and codec.

``dictionary`` is generated from ``firmware/protocol/commands.toml``;
``codec`` frames and encodes by it.  See docs/firmware.md.
"""

from dome_host.protocol.codec import (
    Frame,
    FrameDecoder,
    crc16,
    decode_command,
    decode_message,
    encode_command,
    encode_frame,
    encode_message,
)
from dome_host.protocol.dictionary import PROTOCOL_VERSION, SCHEMA_HASH

__all__ = [
    "Frame", "FrameDecoder", "crc16", "decode_command", "decode_message",
    "encode_command", "encode_frame", "encode_message",
    "PROTOCOL_VERSION", "SCHEMA_HASH",
]
