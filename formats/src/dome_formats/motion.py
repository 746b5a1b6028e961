"""``motion.json``: the head's motion during a capture, as processing measured it.

Written by ``dome process`` into its run folder (``derivatives/<run>/``,
beside ``summary.json``) from the session's motion probes
(``steps[].probe``): one pose per probe, relative to the first probe (the
scan's pose), and what processing did about it.  A refused session keeps
the document in its ``.partial`` run folder.
"""

from __future__ import annotations

from dome_formats.declare import Document, Field

MOTION_FILE = "motion.json"
MOTION_STATUSES = ("not_measured", "compensated", "ignored", "refused")

PROBE_POSE = Document("probe_pose", "The head's pose at one motion probe", (
    Field("step", "integer", "the probe's plan step"),
    Field("time_s", "number", "its time from the sequence's first trigger (the ledger's ticks)", unit="s"),
    Field("rotvec_rad", "array", "rotation vector of R (axis times angle)", unit="rad", of="number"),
    Field("t_mm", "array", "translation", unit="mm", of="number"),
    Field("displacement_mm", "number", "the largest displacement of a scan vertex at this pose", unit="mm"),
    Field("residual", "number", "RMS brightness residual after the rigid fit, as a fraction of the "
                                "reference probe's median", nullable=True),
    Field("points", "integer", "scan vertices (summed over cameras) the pose was fitted to"),
    Field("set_aside", "boolean", "true when the fit's residual was over 3 times the probes' median: "
                                  "the pose is reported but not used (the poses between kept probes are)",
          required=False),
))

MOTION = Document("motion", f"{MOTION_FILE}: the head's measured motion (a processing run's)", (
    Field("status", "string", "what processing did", enum=MOTION_STATUSES),
    Field("text", "string", "the same in a sentence: how much the head moved and what was done"),
    Field("peak_mm", "number", "the largest displacement of a scan vertex over the probes", unit="mm",
          required=False),
    Field("refuse_above_mm", "number", "the refusal threshold in force", unit="mm", required=False),
    Field("centre_mm", "array", "the rotation centre (the scan's centroid)", unit="mm", of="number",
          required=False),
    Field("model", "string", "how a pose maps scan points to where the head was", required=False),
    Field("probes", "array", "one pose per probe, in time order (empty when not measured)", of=PROBE_POSE),
))
