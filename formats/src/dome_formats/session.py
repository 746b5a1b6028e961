"""The session folder's documents, declared once: file names, manifest, ledger lines, run start and stop.

A session is a run after Bluesky's documents: ``session.json`` is the
manifest, written once when the session is created (what was planned:
subject, plan, steps, cameras, controller, calibration references); the
ledger ``events.jsonl`` then receives, one JSON line each, a **run start**
(``started``, or ``resumed`` for a resumed run), an **event** per frame
(``ok``, ``rejected``, ``missing``), **notes** (``fault``, ``scan``) and a
**run stop** (``stopped``: the exit status and the counts) when a run ends.
Whatever wants a session's final state reads its last stop document
(:func:`dome_formats.ledger.session_state`); sessions written before the
stop document existed carry their final ``status`` in the manifest and stay
readable.

Every line of the ledger has a ``status`` that says which document it is.
The layout, the documents and the vocabulary below are the only place these
names are spelled; the writer, the validator, resume, processing's reader,
the JSON Schema (``formats/schema/session.schema.json``) and the tables of
``docs/data-formats.md`` come from here.
"""

from __future__ import annotations

from enum import Enum

from dome_formats.declare import Document, Field, OneOf
from dome_formats.subject import AGE_MAX_YEARS, CONDITIONS, GENDERS, SKIN_TYPES

# ---- the layout of a session folder

MANIFEST_FILE = "session.json"
LEDGER_FILE = "events.jsonl"
RAW_DIR = "raw.zarr"
TRUTH_DIR = "truth"
DERIVATIVES_DIR = "derivatives"
SUBJECT_PREFIX, SESSION_PREFIX = "sub-", "ses-"
SESSION_GLOB = f"{SUBJECT_PREFIX}*/{SESSION_PREFIX}*"
SCHEMA_ID = "facedome.session/1"

# raw.zarr as written and read (a producer outside this project writes exactly this)
RAW_ZARR_FORMAT = 3
RAW_DTYPE = "<u2"
RAW_CODECS = ({"name": "bytes", "configuration": {"endian": "little"}},)


def raw_chunk_key(step: int, frame_ndim: int) -> str:
    """The chunk file of ``step`` under ``raw.zarr/<camera>/``: Zarr v3's default chunk key of a
    chunk (1, H, W[, C]) at grid position (step, 0, 0[, 0])."""
    return "/".join(["c", str(int(step))] + ["0"] * int(frame_ndim))


RAW_LAYOUT = (
    ("format", f"Zarr v{RAW_ZARR_FORMAT} (`zarr.json` with `zarr_format: {RAW_ZARR_FORMAT}`): the group "
               f"`{RAW_DIR}`, one array per camera, named as in the manifest's `cameras`"),
    ("shape", "`(n_steps, H, W, 3)` for a demosaiced colour camera (`channels: 3`), `(n_steps, H, W)` for "
              "mono or raw Bayer (`channels: 1`); n_steps = the manifest's `steps`, frame i at index i"),
    ("dtype", "`uint16`, raw sensor codes (black level included, nothing linearised)"),
    ("chunks", "`(1, H, W[, 3])`: one chunk per frame, with Zarr v3's default chunk key encoding "
               "(`/` separator), so frame `step` is the file `c/<step>/0/0/0` (colour) or `c/<step>/0/0` "
               "(mono) under `raw.zarr/<camera>/`"),
    ("codecs", "exactly one, `" + str(RAW_CODECS[0]["name"]) + "` with `endian: little` (no compressor, "
               "no filter): a chunk file is the frame's bytes, row-major, `H * W * C * 2` bytes; "
               "`crc32` in the frame's ledger line is zlib's CRC-32 of those bytes"),
    ("fill_value", "0; a chunk file that exists without an `ok` line is not in the store"),
)


class LineStatus(str, Enum):
    """What a ledger line is: a frame event, a run document, or a note."""

    OK = "ok"                   # a frame stored: its pixels are in raw.zarr
    REJECTED = "rejected"       # a frame that came but failed a match check
    MISSING = "missing"         # a frame that never came in this pass
    STARTED = "started"         # a run starts (the session's first)
    RESUMED = "resumed"         # a run starts on an existing session
    FAULT = "fault"             # what stopped a run, in plain words
    SCAN = "scan"               # the face scanner's mesh was added to the session
    STOPPED = "stopped"         # a run ends: its exit status and counts


FRAME_STATUSES = (LineStatus.OK.value, LineStatus.REJECTED.value, LineStatus.MISSING.value)
START_STATUSES = (LineStatus.STARTED.value, LineStatus.RESUMED.value)


class SessionStatus(str, Enum):
    """A session's state: in the manifest when created, then in each stop document."""

    CAPTURING = "capturing"
    COMPLETE = "complete"
    INCOMPLETE = "incomplete"


# ---- the manifest

PLAN = Document("plan", "The capture plan", (
    Field("leds", "array", "LED channels, in the order they light", of="integer"),
    Field("exposures_us", "array", "the exposures of every LED", unit="us", of="integer"),
    Field("trigger_lines", "map", "camera name to its trigger line (0-15)", of="integer"),
    Field("order", "string", "how LEDs and exposures interleave", enum=("two_pass", "interleaved")),
    Field("settle_us", "integer", "dark time before each exposure", unit="us"),
    Field("frame_period_us", "integer", "one step's period", unit="us"),
    Field("level", "integer", "LED drive level (0-255)"),
    Field("trigger_latency_us", "integer", "software-triggered rigs: each step's LED stays lit this "
                                           "much longer than its exposure (0 otherwise)", unit="us",
          required=False),
    Field("probe_every", "integer", "a motion probe step before every this many steps and after the "
                                    "last (absent: no probes)", required=False),
    Field("probe_led", "integer", "the LED the motion probes light, at the longest exposure",
          required=False),
))

STEP = Document("step", "One controller step", (
    Field("index", "integer", "the step's index: the frame's position in raw.zarr"),
    Field("led", "integer", "the LED channel lit"),
    Field("exposure_index", "integer", "index into plan.exposures_us"),
    Field("exposure_us", "integer", "the trigger width asked for", unit="us"),
    Field("probe", "boolean", "a motion probe (true), repeated through the sequence to measure the "
                              "head's motion; not part of the HDR merge (absent: false)", required=False),
))

CAMERA = Document("camera", "One camera as it was at capture", (
    Field("serial", "string", "the camera's serial number"),
    Field("width", "integer", "image width", unit="px"),
    Field("height", "integer", "image height", unit="px"),
    Field("channels", "integer", "1 mono or raw Bayer, 3 demosaiced colour"),
    Field("bit_depth", "integer", "sensor bit depth", unit="bit"),
    Field("black_level", "integer", "raw value of no light", unit="DN"),
    Field("saturation", "integer", "the highest raw code the camera delivers (the ADC's maximum, 4095 at 12 "
                                   "bits); `dome session validate` calls a frame with a larger code corrupt. "
                                   "Processing does not use it: its saturation threshold is the calibration "
                                   "set's radiometry.json `usable_max_dn`", unit="DN"),
))

CONTROLLER = Document("controller", "The firmware that ran the session", (
    Field("protocol_version", "integer", "the framed protocol's version"),
    Field("tick_hz", "integer", "the controller clock; trigger widths are mcu_end_tick - mcu_start_tick "
                                "ticks at this rate, and processing uses them as each frame's exposure",
          unit="Hz"),
    Field("reset_cause", "string", "the controller's reset cause at identify (power_on, pin, watchdog, ...)"),
    Field("schema_hash", "string", "the command dictionary's hash, 8 hex digits"),
))

OVERRIDE = Document("calibration_override", "A stale calibration accepted on purpose", (
    Field("reason", "string", "why the technician accepted it"),
    Field("time", "string", "when (ISO 8601, UTC)"),
    Field("age_hours", "number", "its age then", unit="h", nullable=True),
    Field("valid_hours", "number", "its validity window", unit="h", nullable=True),
), closed=False)

CALIBRATION_REF = Document("calibration_ref", "The calibration set a session was captured with", (
    Field("uid", "string", "the calibration set's uid", nullable=True),
    Field("folder", "string", "the set's folder, relative to the session folder (not to the store): "
                              "the host writes `../../calibration/<UTC time>`", nullable=True),
    Field("age_hours", "number", "its age at capture", unit="h", required=False),
    Field("valid_hours", "number", "its validity window", unit="h", required=False),
    Field("override", "object", "present when a stale or missing calibration was accepted",
          of=OVERRIDE, required=False),
))

CAPTURE_COUNTS = Document("capture_counts", "What a run stored", (
    Field("frames", "integer", "frames stored in the session (every run so far)"),
    Field("missing", "integer", "frames of the plan not stored"),
    Field("passes", "integer", "controller passes of this run", nullable=True),
    Field("wall_s", "number", "this run's capture time", unit="s", nullable=True),
))

SUBJECT_AT_CAPTURE = Document("subject_at_capture", "What the operator recorded of the subject at "
                              "capture (pseudonymous: never a name)", (
    Field("condition", "string", "the skin's external condition (Weyrich 2006, Sec. 7); null: not "
                                 "recorded, which the reflectance database reads as normal",
          enum=CONDITIONS, nullable=True),
    Field("age_years", "integer", f"age in whole years (0-{AGE_MAX_YEARS})", unit="year",
          nullable=True),
    Field("gender", "string", "gender as the study counts it", enum=GENDERS, nullable=True),
    Field("skin_type", "integer", "Fitzpatrick skin type, 1-6 for I-VI", enum=SKIN_TYPES,
          nullable=True),
))

MANIFEST = Document("manifest", f"{MANIFEST_FILE}: the session's manifest, written once", (
    Field("uid", "string", "the session's uid (UUID 4)"),
    Field("time", "string", "creation time (ISO 8601, UTC)"),
    Field("subject", "string", "pseudonymous subject code, never a name"),
    Field("status", "string", "the state when written (`capturing`); the final state is in the last "
                              "stop document (sessions older than it: here)",
          enum=tuple(s.value for s in SessionStatus)),
    Field("purpose", "string", "why it was captured", enum=("subject", "calibration")),
    Field("operator", "string", "who ran it (a staff code)"),
    Field("plan", "object", "the capture plan", of=PLAN),
    Field("steps", "array", "one entry per controller step", of=STEP),
    Field("cameras", "map", "per camera name", of=CAMERA),
    Field("controller", "object", "the firmware that ran it", of=CONTROLLER),
    Field("calibration", "object", "the calibration set used", of=CALIBRATION_REF),
    Field("versions", "map", "software versions", of="string"),
    Field("capture", "object", "sessions older than the stop document only: the final counts",
          of=CAPTURE_COUNTS, required=False),
    Field("scan", "string", "sessions older than the scan note only: the mesh, relative to the session",
          required=False),
    Field("subject_at_capture", "object", "the subject's condition, age, gender and skin type, when "
                                          "the capture was given any", of=SUBJECT_AT_CAPTURE,
          required=False),
))

# ---- the ledger's lines

_FRAME_FIELDS = (
    Field("camera", "string", "where the frame is in raw.zarr: the camera"),
    Field("step", "integer", "and the step"),
    Field("pass", "integer", "0 for the sequence, 1.. for repair passes"),
)
_MATCHED_FIELDS = (
    Field("led", "integer", "the step's LED"),
    Field("exposure_index", "integer", "the step's exposure index"),
    Field("exposure_us", "integer", "the step's exposure", unit="us"),
    Field("frame_id", "integer", "the camera's own frame counter"),
    Field("device_tick", "integer", "the camera's own timestamp", unit="device tick"),
    Field("mcu_start_tick", "integer", "the trigger's rising edge, from the controller's frame report",
          unit="MCU tick"),
    Field("mcu_end_tick", "integer", "its falling edge", unit="MCU tick"),
    Field("host_time", "number", "host wall clock when the frame was matched", unit="s since the epoch"),
    Field("software_trigger", "map", "software-triggered rigs only: `step`, `rise_tick` (the "
                                     "controller's trigger_rise), `report_host_time` and "
                                     "`fire_host_time` (host monotonic s), `fire_tick`, "
                                     "`arrival_host_time`; frame_id is then the step the frame answered",
          of="any", required=False),
)

FRAME_OK = Document("frame_ok", "A stored frame", (
    *_FRAME_FIELDS, *_MATCHED_FIELDS,
    Field("status", "string", "a stored frame", enum=(LineStatus.OK.value,)),
    Field("crc32", "integer", "CRC-32 of the frame's little-endian uint16 pixels, checked by "
                              "`dome session validate`"),
))

FRAME_REJECTED = Document("frame_rejected", "A frame that failed a match check: not stored", (
    *_FRAME_FIELDS, *_MATCHED_FIELDS,
    Field("status", "string", "a frame not stored", enum=(LineStatus.REJECTED.value,)),
    Field("frame_status", "string", "the camera's own status of the frame"),
    Field("frame_exposure_us", "number", "the exposure the camera measured", unit="us"),
    Field("reason", "string", "why, in plain words"),
))

FRAME_MISSING = Document("frame_missing", "A frame that never came in a pass", (
    *_FRAME_FIELDS,
    Field("status", "string", "no frame", enum=(LineStatus.MISSING.value,)),
))

RUN_START = Document("run_start", "A run starts (the capture, or a resume of it)", (
    Field("status", "string", "which start", enum=START_STATUSES),
    Field("run", "string", "this run's uid (UUID 4); its stop document names it"),
    Field("host_time", "number", "host wall clock", unit="s since the epoch"),
    Field("missing", "integer", "resumed runs: the frames it sets out to shoot", required=False),
    Field("torn_ledger_bytes", "integer", "resumed runs: bytes of a torn last ledger line cut away",
          unit="B", required=False),
    Field("controller", "map", "resumed runs: what was found on the controller", of="any", required=False),
    Field("reset_cause", "string", "resumed runs: the controller's reset cause", required=False),
))

FAULT = Document("fault", "What stopped a run", (
    Field("status", "string", "a fault", enum=(LineStatus.FAULT.value,)),
    Field("host_time", "number", "host wall clock", unit="s since the epoch"),
    Field("text", "string", "what happened, in plain words"),
    Field("hint", "string", "what to do"),
    Field("code", "integer", "the exit code it gave"),
))

SCAN = Document("scan", "The face scanner's mesh, added to the session", (
    Field("status", "string", "a scan", enum=(LineStatus.SCAN.value,)),
    Field("host_time", "number", "host wall clock", unit="s since the epoch"),
    Field("scan", "string", "the mesh, relative to the session"),
))

RUN_STOP = Document("run_stop", "A run ends: the session's state from now on", (
    Field("status", "string", "a stop", enum=(LineStatus.STOPPED.value,)),
    Field("run", "string", "the uid of the run it ends", nullable=True),
    Field("host_time", "number", "host wall clock", unit="s since the epoch"),
    Field("exit_status", "string", "the session's state", enum=(SessionStatus.COMPLETE.value,
                                                                SessionStatus.INCOMPLETE.value)),
    Field("reason", "string", "why it stopped short, in plain words (empty when complete)"),
    Field("capture", "object", "the counts", of=CAPTURE_COUNTS),
))

LEDGER_LINE = OneOf("ledger_line", f"One line of {LEDGER_FILE}", "status",
                    (FRAME_OK, FRAME_REJECTED, FRAME_MISSING, RUN_START, FAULT, SCAN, RUN_STOP))

DOCUMENTS = {MANIFEST_FILE: MANIFEST, LEDGER_FILE: LEDGER_LINE}
