"""Scenes as small TOML files: which rig, which subject or target, which
effects, which seed.  Parsing is strict (an unknown table, key or effect is
an error that names the file, the table and the allowed values), and only
the named effects are computed: the renderer and the sensors are built with
exactly those switched on.

Example (``simulators/scenes/face_full.toml``)::

    [scene]
    name = "face_full"
    seed = 11
    effects = ["specular", "micro_normals", "shadows", "subsurface", "beam_spread",
               "bayer", "noise", "vignetting", "response"]

    [rig]
    kind = "paper"        # "paper" (150 LEDs, 16 cameras) or "demo"
    size_px = 325

    [subject]
    kind = "face"         # "face", "fluorilon" or "plane"
    population_index = 12

    [capture]
    exposures_s = [0.002, 0.016]
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dome_sim.geodesic import paper_rig
from dome_sim.leds import LedModel
from dome_sim.population import draw_population
from dome_sim.render.mesh_renderer import RENDER_EFFECTS, MeshRenderer
from dome_sim.rig import Rig, demo_rig
from dome_sim.sensor import SensorModel
from dome_sim.subjects import FaceSubject, MeshSubject, fluorilon_patch, make_face, plane_patch

SENSOR_EFFECTS = frozenset({"bayer", "demosaic", "noise", "vignetting", "response"})
EFFECTS = RENDER_EFFECTS | SENSOR_EFFECTS

# table -> key -> (type(s), default); a default of ... means required
SCHEMA = {
    "scene": {"name": (str, ...), "seed": (int, 0), "effects": (list, ...), "description": (str, "")},
    "rig": {"kind": (str, "paper"), "size_px": (int, 325), "day": ((int, float), 0.0),
            "dim_led": (int, -1), "dim_factor": ((int, float), 0.95), "shadow_map_px": (int, 1024)},
    "subject": {"kind": (str, "face"), "population_seed": (int, 0), "population_index": (int, -1),
                "texture_px": (int, 512), "reflectance": ((int, float), 0.99),
                "albedo": (list, [0.8, 0.8, 0.8])},
    "capture": {"exposures_s": (list, [0.002, 0.016])},
}
CHOICES = {("rig", "kind"): ("paper", "demo"), ("subject", "kind"): ("face", "fluorilon", "plane")}


class SceneError(ValueError):
    """A scene file that cannot be used; the message says where and what to write instead."""


@dataclass
class SceneSpec:
    """A parsed scene file: tables with defaults filled in."""

    path: str
    name: str
    seed: int
    effects: frozenset
    rig: dict = field(default_factory=dict)
    subject: dict = field(default_factory=dict)
    capture: dict = field(default_factory=dict)
    description: str = ""


def parse_scene(text: str, path: str = "<string>") -> SceneSpec:
    """Parse and validate a scene's TOML ``text``; raises :class:`SceneError`."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"scene file {path}: not valid TOML ({exc})") from exc
    unknown = set(doc) - set(SCHEMA)
    if unknown:
        raise SceneError(f"scene file {path}: unknown table(s) {sorted(unknown)}; allowed: {sorted(SCHEMA)}")
    tables = {}
    for table, keys in SCHEMA.items():
        given = doc.get(table, {})
        if not isinstance(given, dict):
            raise SceneError(f"scene file {path}: '{table}' must be a table ([{table}])")
        bad = set(given) - set(keys)
        if bad:
            raise SceneError(f"scene file {path}: [{table}] has unknown key(s) {sorted(bad)}; "
                             f"allowed: {sorted(keys)}")
        out = {}
        for key, (kind, default) in keys.items():
            if key not in given:
                if default is ...:
                    raise SceneError(f"scene file {path}: [{table}] needs '{key}'")
                out[key] = default
                continue
            value = given[key]
            if isinstance(value, bool) or not isinstance(value, kind):
                raise SceneError(f"scene file {path}: [{table}] {key} = {value!r} should be "
                                 f"{getattr(kind, '__name__', 'a number')}")
            allowed = CHOICES.get((table, key))
            if allowed and value not in allowed:
                raise SceneError(f"scene file {path}: [{table}] {key} = {value!r}; choose one of {list(allowed)}")
            out[key] = value
        tables[table] = out
    effects = tables["scene"]["effects"]
    bad = [e for e in effects if e not in EFFECTS]
    if bad:
        raise SceneError(f"scene file {path}: unknown effect(s) {bad}; known effects: {sorted(EFFECTS)}")
    if "demosaic" in effects and "bayer" not in effects:
        raise SceneError(f"scene file {path}: 'demosaic' needs 'bayer' in the effects")
    if tables["subject"]["kind"] != "face" and {"subsurface", "motion"} & set(effects):
        raise SceneError(f"scene file {path}: 'subsurface' and 'motion' need a face subject")
    exposures = tables["capture"]["exposures_s"]
    if not exposures or not all(isinstance(x, (int, float)) and x > 0 for x in exposures):
        raise SceneError(f"scene file {path}: [capture] exposures_s must be positive numbers of seconds")
    return SceneSpec(path=path, name=tables["scene"]["name"], seed=tables["scene"]["seed"],
                     effects=frozenset(effects), rig=tables["rig"], subject=tables["subject"],
                     capture=tables["capture"], description=tables["scene"]["description"])


def load_scene(path: str | Path) -> SceneSpec:
    """Read and validate a scene file."""
    p = Path(path)
    return parse_scene(p.read_text(), str(p))


@dataclass
class Scene:
    """A built scene: the rig, its LEDs and sensors, the subject and the renderer."""

    spec: SceneSpec
    rig: Rig
    leds: LedModel
    sensors: list[SensorModel]
    mesh: MeshSubject
    face: FaceSubject | None
    renderer: MeshRenderer
    exposures_s: tuple[float, ...]

    def frame(self, cam_index: int, channel: int, exposure_s: float, rng: np.random.Generator,
              t_s: float | None = None) -> np.ndarray:
        """One raw frame (H, W) or (H, W, 3) uint16."""
        return self.sensors[cam_index].expose(self.renderer.render(cam_index, channel, t_s), exposure_s, rng)


def build_scene(spec: SceneSpec) -> Scene:
    """Construct everything a scene names, with only its effects switched on."""
    r, s, fx = spec.rig, spec.subject, spec.effects
    rig = paper_rig(spec.seed, size_px=r["size_px"]) if r["kind"] == "paper" else \
        demo_rig(size_px=r["size_px"], seed=spec.seed)
    leds = LedModel.from_rig(rig, spec.seed)
    if r["dim_led"] >= 0:
        leds = leds.with_dimmed(r["dim_led"], float(r["dim_factor"]))
    face = None
    if s["kind"] == "face":
        params = None
        if s["population_index"] >= 0:
            params = draw_population(s["population_seed"])[s["population_index"]]
        face = make_face(spec.seed, params, texture_px=s["texture_px"], motion="motion" in fx)
        mesh = face.mesh
    elif s["kind"] == "fluorilon":
        mesh = fluorilon_patch(float(s["reflectance"]))
    else:
        mesh = plane_patch(albedo=tuple(float(x) for x in s["albedo"]))
    renderer = MeshRenderer(mesh, rig, leds, fx, shadow_map_px=r["shadow_map_px"], day=float(r["day"]))
    flags = {"bayer": "bayer" in fx, "demosaic": "demosaic" in fx, "noise": "noise" in fx,
             "vignetting": "vignetting" in fx, "nonlinear": "response" in fx}
    sensors = [SensorModel.from_camera(c, spec.seed, **flags) for c in rig.cameras]
    return Scene(spec, rig, leds, sensors, mesh, face, renderer,
                 tuple(float(x) for x in spec.capture["exposures_s"]))
