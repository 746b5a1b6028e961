"""Scene files: strict parsing with clear messages, and only the named effects computed."""

from pathlib import Path

import numpy as np
import pytest

from dome_sim.scenes_toml import SceneError, build_scene, load_scene, parse_scene

SCENES = sorted((Path(__file__).parents[1] / "scenes").glob("*.toml"))
BASE = """
[scene]
name = "t"
seed = 1
effects = {effects}

[rig]
kind = "paper"
size_px = 48
shadow_map_px = 128

[subject]
kind = "{kind}"
texture_px = 64
"""


def scene(effects="[]", kind="plane", extra=""):
    return parse_scene(BASE.format(effects=effects, kind=kind) + extra, "test.toml")


@pytest.mark.parametrize("path", SCENES, ids=[p.name for p in SCENES])
def test_example_scenes_parse(path):
    spec = load_scene(path)
    assert spec.name == path.stem and spec.effects


def test_there_are_example_scenes():
    assert len(SCENES) >= 4


@pytest.mark.parametrize("text, message", [
    ("[scene]\nname='a'\neffects=[]\nsede=3\n", r"\[scene\] has unknown key\(s\) \['sede'\]; allowed"),
    ("[scene]\nname='a'\neffects=[]\n[lights]\nx=1\n", r"unknown table\(s\) \['lights'\]"),
    ("[scene]\nname='a'\neffects=['specular', 'glitter']\n", r"unknown effect\(s\) \['glitter'\]; known"),
    ("[scene]\nname='a'\neffects=[]\n[rig]\nsize_px='big'\n", r"size_px = 'big' should be int"),
    ("[scene]\neffects=[]\n", r"\[scene\] needs 'name'"),
    ("[scene]\nname='a'\neffects=['demosaic']\n", r"'demosaic' needs 'bayer'"),
    ("[scene]\nname='a'\neffects=[]\n[subject]\nkind='statue'\n", r"choose one of \['face'"),
    ("[scene]\nname='a'\neffects=['subsurface']\n[subject]\nkind='plane'\n", r"need a face subject"),
    ("[scene]\nname='a'\neffects=[]\n[capture]\nexposures_s=[0.01, -1]\n", r"positive numbers"),
    ("[scene\nname='a'", r"not valid TOML"),
])
def test_bad_scene_files_are_refused_with_a_clear_message(text, message):
    with pytest.raises(SceneError, match=message):
        parse_scene(text, "bad.toml")


def test_only_the_named_effects_are_built():
    bare = build_scene(scene("[]"))
    assert bare.renderer.effects == frozenset()
    s = bare.sensors[0]
    assert not (s.bayer or s.noise or s.vignetting or s.nonlinear)
    full = build_scene(scene('["specular", "shadows", "bayer", "noise", "vignetting", "response"]'))
    assert full.renderer.effects == {"specular", "shadows"}
    assert full.sensors[0].bayer and full.sensors[0].noise and full.sensors[0].nonlinear
    raw = full.frame(6, 75, 0.01, np.random.default_rng(0))
    assert raw.shape == (38, 48) and raw.dtype == np.uint16
    bare.frame(6, 75, 0.01, np.random.default_rng(0))
    assert bare.renderer.stats["shadow_maps"] == 0 and bare.renderer.stats["specular_evaluations"] == 0


def test_a_dimmed_led_scene_and_a_face_scene_build():
    spec = scene("[]", "fluorilon", "\n".join(["", "[capture]", "exposures_s = [0.002]"]))
    spec.rig.update(dim_led=37, dim_factor=0.95, day=3)
    sc = build_scene(spec)
    assert sc.leds.drift(37, 3) == pytest.approx(0.95 * sc.leds.with_dimmed(37, 1.0).drift(37, 3))
    face = build_scene(scene('["specular"]', "face"))
    assert face.face is not None and face.mesh.n_triangles == 40000
