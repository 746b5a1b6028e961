"""The link to the controller: acknowledged commands, async messages.

One command is in flight at a time (stop and wait).  The MCU acknowledges
a command with a frame whose seq is the one it expects next, carrying the
command's response, an error, or nothing.  A lost frame or answer is
retransmitted byte for byte after a timeout that doubles up to a cap; the
MCU answers a retransmission from its cache and never runs it twice.  A
`nak` means the MCU expects another seq (after a host restart): the host
adopts it and sends again.  Async messages (frame_report, plan_done,
shutdown) go to subscriber queues with the host time they arrived.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass
from typing import Any, Protocol

from dome_host.errors import HardwareError, ProtocolMismatch, SafetyShutdown
from dome_host.mcu.clock_sync import ClockSync
from dome_host.mcu.plan import PlanLimits, PlanStep, validate_plan
from dome_host.protocol.codec import FrameDecoder, decode_message, encode_command, encode_frame
from dome_host.protocol.dictionary import (
    COMMANDS, ERRORS, MESSAGES, PROTOCOL_VERSION, RESET_CAUSES, SCHEMA_HASH, SHUTDOWN_REASONS,
)

FIRST_RTO_S = 0.025
MAX_RTO_S = 0.2
MAX_RETRIES = 8
UNDECODABLE = "<undecodable>"


class Port(Protocol):
    """What the link needs of a serial port (pyserial's Serial fits)."""

    def read(self, n: int) -> bytes: ...
    def write(self, data: bytes) -> int | None: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class Identity:
    protocol_version: int
    schema_hash: int
    reset_cause: str
    tick_hz: int
    max_steps: int
    n_leds: int
    n_triggers: int
    max_led_on_us: int
    min_period_us: int
    heartbeat_timeout_ms: int


@dataclass(frozen=True)
class Message:
    name: str
    fields: dict
    host_time: float   # time.monotonic() when the frame arrived


def shutdown_text(reason: int) -> str:
    """The operator text of a shutdown reason, verbatim from the schema."""
    name, text = SHUTDOWN_REASONS.get(reason, ("unknown", f"unknown shutdown reason {reason}"))
    return f"{name}: {text}"


class McuLink:
    def __init__(self, port: Port, name: str = "controller"):
        self.port = port
        self.name = name
        self.clock = ClockSync()
        self.identity: Identity | None = None
        self.shutdown_reason: int | None = None   # last async shutdown seen
        self.retransmits = 0
        self._decoder = FrameDecoder()
        self._seq = 0
        self._call_lock = threading.Lock()
        self._cv = threading.Condition()
        self._reply: tuple[int, str | None, dict, float] | None = None
        self._subs: dict[str, list[queue.Queue]] = {}
        self._closed = threading.Event()
        self._hb_stop: threading.Event | None = None
        self._hb_thread: threading.Thread | None = None
        self.heartbeat_error: Exception | None = None
        self._reader = threading.Thread(target=self._read_loop, name=f"{name}-rx", daemon=True)
        self._reader.start()
        # A lone sync flushes any half frame the MCU holds from a previous host.
        self.port.write(b"\x7e")

    @classmethod
    def open_serial(cls, path: str, baudrate: int = 1_000_000) -> "McuLink":
        import serial  # pyserial; imported here so tests with fake ports need no device

        try:
            port = serial.Serial(path, baudrate=baudrate, timeout=0.05)
        except serial.SerialException as e:
            raise HardwareError(f"cannot open the controller link {path}: {e}",
                                hint="check the cable, or start the simulator (dome sim up)") from e
        port.reset_input_buffer()
        return cls(port, name=path)

    @classmethod
    def open_hid(cls, vid: int | None = None, pid: int | None = None,
                 path: bytes | None = None) -> "McuLink":
        """The link over USB HID reports (transport_hid.HidPort)."""
        from dome_host.mcu.transport_hid import USB_PID, USB_VID, HidPort

        port = HidPort.open(vid or USB_VID, pid or USB_PID, path=path)
        return cls(port, name=port.name)

    @classmethod
    def open_can(cls, interface: str, channel: str, **kwargs: Any) -> "McuLink":
        """The link over CAN (transport_can.CanPort), e.g. ("slcan", "/dev/ttyACM0", bitrate=500000)."""
        from dome_host.mcu.transport_can import CanPort

        try:
            port = CanPort.open(interface, channel, **kwargs)
        except Exception as e:  # python-can raises its own CanError family, or OSError
            raise HardwareError(f"cannot open the controller's CAN link {interface}:{channel}: {e}",
                                hint="check the CAN adapter and its bit rate") from e
        return cls(port, name=port.name)

    # ---- receiving

    def _read_loop(self) -> None:
        while not self._closed.is_set():
            try:
                # One byte with the port's timeout, then whatever else has
                # arrived: a plain read(256) would wait for 256 bytes.
                data = self.port.read(1)
                waiting = getattr(self.port, "in_waiting", 0) if data else 0
                if waiting:
                    data += self.port.read(waiting)
            except Exception:
                if self._closed.is_set():
                    return
                time.sleep(0.01)
                continue
            if not data:
                continue
            t = time.monotonic()
            for frame in self._decoder.feed(data):
                self._on_frame(frame.seq, frame.payload, t)

    def _on_frame(self, seq: int, payload: bytes, t: float) -> None:
        if not payload:
            name, fields = None, {}
        else:
            try:
                name, fields = decode_message(payload)
            except ValueError:
                # Not in this host's dictionary: hand it to the waiting call,
                # which reports a protocol mismatch instead of timing out.
                name, fields = UNDECODABLE, {"raw": payload}
        if name in MESSAGES and MESSAGES[name]["async"]:
            if name == "shutdown":
                self.shutdown_reason = fields["reason"]
            msg = Message(name, fields, t)
            for q in list(self._subs.get(name, ())):
                q.put(msg)
            return
        with self._cv:
            self._reply = (seq, name, fields, t)
            self._cv.notify_all()

    def subscribe(self, name: str, into=None) -> "queue.Queue[Message]":
        """A queue that receives every ``name`` message.

        ``into`` (anything with ``put``) receives them instead of a new queue, so that one
        consumer can wait on several message kinds, and on its own items, in one place.
        """
        if name not in MESSAGES or not MESSAGES[name]["async"]:
            asyncs = [n for n, m in MESSAGES.items() if m["async"]]
            raise ValueError(f"{name!r} is not an async message; choose from {asyncs}")
        q: queue.Queue[Message] = into if into is not None else queue.Queue()
        self._subs.setdefault(name, []).append(q)
        return q

    def unsubscribe(self, name: str, q: queue.Queue) -> None:
        if q in self._subs.get(name, []):
            self._subs[name].remove(q)

    # ---- commands

    def call(self, name: str, timeout_s: float = 1.0, **fields: int) -> dict:
        """Sends a command, waits for its acknowledgement and response."""
        return self.call_timed(name, timeout_s, **fields)[0]

    def call_timed(self, name: str, timeout_s: float = 1.0, **fields: int) -> tuple[dict, float, float]:
        """call(), also returning the host times the answered frame was sent and its answer came."""
        if self._closed.is_set():
            raise HardwareError(f"{self.name}: the link is closed")
        payload = encode_command(name, **fields)
        with self._call_lock:
            return self._transact(name, payload, timeout_s)

    def _transact(self, name: str, payload: bytes, timeout_s: float) -> tuple[dict, float, float]:
        deadline = time.monotonic() + timeout_s
        rto, tries = FIRST_RTO_S, 0
        frame = encode_frame(self._seq, payload)
        while True:
            with self._cv:
                self._reply = None
            t_sent = time.monotonic()
            self.port.write(frame)
            reply = self._wait_reply((self._seq + 1) & 0xFF, min(t_sent + rto, deadline))
            if reply is not None:
                seq, rname, rfields, t_recv = reply
                if rname == "nak":
                    self._seq = seq          # the MCU told us what it expects
                    frame = encode_frame(self._seq, payload)
                else:
                    self._seq = seq
                    return self._answer(name, rname, rfields), t_sent, t_recv
            tries += 1
            self.retransmits += 1
            if tries > MAX_RETRIES or time.monotonic() >= deadline:
                raise HardwareError(
                    f"{self.name}: no answer to {name} after {tries} tries in {timeout_s:.1f} s",
                    hint="is the controller powered and connected? (dome doctor checks the link)")
            rto = min(rto * 2, MAX_RTO_S)

    def _wait_reply(self, want_seq: int, until: float):
        with self._cv:
            while True:
                r = self._reply
                # Only a nak or an answer acknowledging this frame counts: a
                # late duplicate answer to the previous command is skipped.
                if r is not None and (r[1] == "nak" or r[0] == want_seq):
                    return r
                self._reply = None
                left = until - time.monotonic()
                if left <= 0:
                    return None
                self._cv.wait(left)

    def _answer(self, name: str, rname: str | None, rfields: dict) -> dict:
        if rname == "error":
            code = rfields["code"]
            ename, text = ERRORS.get(code, ("unknown", f"error code {code}"))
            if ename == "shutdown_latched":
                reason = ("" if self.shutdown_reason is None
                          else f" ({shutdown_text(self.shutdown_reason)})")
                raise SafetyShutdown(f"{self.name} refused {name}: {text}{reason}",
                                     hint="fix the cause, then clear the shutdown")
            raise HardwareError(f"{self.name} refused {name}: {text}")
        if rname == UNDECODABLE:
            raw = rfields["raw"]
            if name == "identify" and len(raw) >= 7:
                # protocol_version and schema_hash lead identify_response in every version.
                self._check_version(int.from_bytes(raw[1:3], "little"),
                                    int.from_bytes(raw[3:7], "little"))
            raise ProtocolMismatch(f"{self.name} answered {name} with a message this host cannot "
                                   f"decode (id {raw[0]:#04x}, {len(raw)} bytes)",
                                   hint="host and firmware protocol differ: run identify")
        expected = COMMANDS[name]["response"]
        if rname != expected:
            raise ProtocolMismatch(f"{self.name} answered {name} with {rname or 'a bare ack'}, "
                                   f"expected {expected or 'a bare ack'}",
                                   hint="host and firmware protocol differ: run identify")
        return rfields

    # ---- the commands by name

    def identify(self) -> Identity:
        r = self.call("identify")
        self._check_version(r["protocol_version"], r["schema_hash"])
        ident = Identity(**{**r, "reset_cause": RESET_CAUSES.get(r["reset_cause"], "unknown")})
        self.identity = ident
        self.clock.tick_hz = ident.tick_hz
        return ident

    def _check_version(self, version: int, schema_hash: int) -> None:
        if version == PROTOCOL_VERSION and schema_hash == SCHEMA_HASH:
            return
        if version < PROTOCOL_VERSION:
            side = "update the firmware (make firmware, then flash it)"
        elif version > PROTOCOL_VERSION:
            side = "update the host software (dome_host) to the firmware's version"
        else:
            side = ("rebuild and flash the firmware from this host's checkout "
                    "(same protocol version, different commands.toml)")
        raise ProtocolMismatch(
            f"{self.name} speaks protocol v{version} schema {schema_hash:#010x}; this host "
            f"speaks v{PROTOCOL_VERSION} schema {SCHEMA_HASH:#010x}: {side}", hint=side)

    def limits(self) -> PlanLimits:
        if self.identity is None:
            return PlanLimits()
        i = self.identity
        return PlanLimits(max_steps=i.max_steps, n_leds=i.n_leds, n_triggers=i.n_triggers,
                          max_led_on_us=i.max_led_on_us, min_period_us=i.min_period_us)

    def status(self) -> dict:
        return self.call("get_status")

    def upload_plan(self, steps: list[PlanStep]) -> None:
        validate_plan(steps, self.limits())
        self.call("plan_clear")
        for i, s in enumerate(steps):
            self.call("plan_step", index=i, led=s.led, level=s.level, settle_us=s.settle_us,
                      exposure_us=s.exposure_us, period_us=s.period_us,
                      trigger_mask=s.trigger_mask)

    def start_plan(self, start_tick: int) -> None:
        self.call("plan_start", start_tick=start_tick)

    def abort_plan(self) -> None:
        self.call("plan_abort")

    def emergency_stop(self) -> None:
        self.call("emergency_stop")

    def clear_shutdown(self) -> None:
        self.call("clear_shutdown")
        self.shutdown_reason = None

    # ---- heartbeat

    def start_heartbeat(self, period_s: float = 0.2, timeout_ms: int = 0) -> None:
        """Heartbeats every period_s; timeout_ms 0 keeps the firmware's timeout."""
        self.stop_heartbeat()
        self.call("heartbeat", timeout_ms=timeout_ms)
        stop = threading.Event()

        def beat() -> None:
            while not stop.wait(period_s):
                try:
                    self.call("heartbeat", timeout_s=max(period_s, 0.1), timeout_ms=0)
                    self.heartbeat_error = None
                except Exception as e:  # keep beating; the firmware decides when it is too late
                    self.heartbeat_error = e

        self._hb_stop = stop
        self._hb_thread = threading.Thread(target=beat, name=f"{self.name}-heartbeat", daemon=True)
        self._hb_thread.start()

    def stop_heartbeat(self) -> None:
        if self._hb_stop is not None:
            self._hb_stop.set()
            if self._hb_thread is not None:
                self._hb_thread.join()
        self._hb_stop = self._hb_thread = None

    def close(self) -> None:
        self.stop_heartbeat()
        self._closed.set()
        try:
            self.port.close()
        finally:
            self._reader.join(timeout=1.0)

    def __enter__(self) -> "McuLink":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
