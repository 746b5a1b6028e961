"""``dome render``: the examples of docs/rendering.md run as written, and bad requests are refused clearly."""

import json
import os
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from dome_host.cli import main
from skin_model.maps.exr import read_exr

pytestmark = pytest.mark.slow      # ~40 s: the example head is built and rendered several times

DOC = Path(__file__).resolve().parents[2] / "docs" / "rendering.md"


def _example_lines():
    """The ``dome ...`` lines of the doc's ```console blocks (``$ `` prompts dropped)."""
    lines = []
    for block in re.findall(r"^```console\n(.*?)^```", DOC.read_text(), re.M | re.S):
        lines += [ln[2:] for ln in block.splitlines() if ln.startswith("$ dome ")]
    return lines


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """Every example of the doc but ``compare`` (which needs a processed session), run in one folder."""
    folder = tmp_path_factory.mktemp("render_doc")
    cwd = os.getcwd()
    os.chdir(folder)
    codes = []
    try:
        for line in _example_lines():
            argv = shlex.split(line)[1:]
            if argv[:2] == ["render", "compare"]:
                continue
            codes.append((line, main(argv)))
    finally:
        os.chdir(cwd)
    return folder, codes


def test_the_docs_examples_run(example):
    folder, codes = example
    assert len(codes) >= 3
    assert all(code == 0 for _, code in codes), codes
    channels, header = read_exr(folder / "ex" / "cam00_led1.exr")
    assert set(channels) == {"R", "G", "B", "A"}
    assert (folder / "ex" / "cam00_led1.png").is_file()
    face = channels["A"] > 0
    assert face.mean() > 0.2 and np.all(np.isfinite(channels["R"])) and channels["R"][face].max() > 0


def test_no_subsurface_render_differs_only_by_the_diffuse_pass(example):
    folder, _ = example
    a, _ = read_exr(folder / "ex" / "cam00_led1.exr")
    b, _ = read_exr(folder / "ex" / "cam00_led1_local.exr")
    face = a["A"] > 0
    ratio = b["G"][face].sum() / a["G"][face].sum()
    assert 0.97 < ratio < 1.03       # energy: the dipole moves light, it neither makes nor loses it (Eq. 7)


def test_refusals_say_what_was_wrong(example, tmp_path, capsys):
    folder, _ = example
    pkg, cal = str(folder / "ex" / "face_model"), str(folder / "ex" / "calibration")
    assert main(["render", pkg, "--camera", "cam00", "--led", "1", "--out", str(tmp_path / "a.exr")]) == 2
    assert "--calibration" in capsys.readouterr().err
    assert main(["render", pkg, "--calibration", cal, "--camera", "cam99", "--led", "1",
                 "--out", str(tmp_path / "b.exr")]) == 3
    assert "cam99" in capsys.readouterr().err
    assert main(["render", pkg, "--calibration", cal, "--camera", "cam00", "--led", "77",
                 "--out", str(tmp_path / "c.exr")]) == 3
    assert "LED 77" in capsys.readouterr().err
    assert main(["render", pkg, "--calibration", cal, "--camera", "cam00", "--led", "1",
                 "--out", str(folder / "ex" / "cam00_led1.exr")]) == 2
    assert "never overwrites" in capsys.readouterr().err
    assert main(["render", "compare", str(tmp_path), "--out", str(tmp_path / "cmp")]) == 3
    assert not (tmp_path / "cmp").exists()


def test_json_output_names_the_files(example, tmp_path, capsys):
    folder, _ = example
    code = main(["--json", "render", str(folder / "ex" / "face_model"), "--calibration",
                 str(folder / "ex" / "calibration"), "--camera", "cam00", "--led", "0", "--no-subsurface",
                 "--out", str(tmp_path / "j.exr")])
    assert code == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["exr"].endswith("j.exr") and doc["stats"]["subsurface_texels"] == 0


def test_an_environment_map_lights_the_face_with_one_shadow_map_per_direction(example, tmp_path, capsys):
    from skin_model.maps.exr import write_exr
    folder, _ = example
    env = tmp_path / "sky.exr"
    sky = np.zeros((16, 32), np.float32)
    sky[:8] = 2.0                                   # the upper hemisphere only
    write_exr(env, {"R": sky, "G": sky, "B": sky})
    code = main(["--json", "render", str(folder / "ex" / "face_model"), "--calibration",
                 str(folder / "ex" / "calibration"), "--camera", "cam00", "--environment", str(env),
                 "--size", "64", "--no-subsurface", "--out", str(tmp_path / "sky_render.exr")])
    assert code == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["stats"]["lights"] == 64 and doc["stats"]["shadow_maps"] == 64
    img, _ = read_exr(tmp_path / "sky_render.exr")
    face = img["A"] > 0
    assert np.all(np.isfinite(img["G"])) and img["G"][face].min() >= 0 and img["G"][face].mean() > 0


def test_a_preset_sets_the_samples_and_samples_wins(example, tmp_path):
    folder, _ = example
    base = ["render", str(folder / "ex" / "face_model"), "--calibration", str(folder / "ex" / "calibration"),
            "--camera", "cam00", "--led", "0", "--size", "128"]
    assert main([*base, "--preset", "fast", "--out", str(tmp_path / "fast.exr")]) == 0
    assert main([*base, "--samples", "4", "--out", str(tmp_path / "four.exr")]) == 0
    assert main([*base, "--preset", "fast", "--samples", "32", "--out", str(tmp_path / "over.exr")]) == 0
    assert main([*base, "--out", str(tmp_path / "default.exr")]) == 0
    img = {k: read_exr(tmp_path / f"{k}.exr")[0] for k in ("fast", "four", "over", "default")}
    chans = sorted(img["fast"])
    # the fast preset's render_samples is 4 (skin_model.pipeline.presets): the same image as --samples 4,
    # bit for bit; --samples overrides the preset, so "over" is the default's 32-sample image
    assert all(np.array_equal(img["fast"][c], img["four"][c]) for c in chans)
    assert all(np.array_equal(img["over"][c], img["default"][c]) for c in chans)
    assert not all(np.array_equal(img["fast"][c], img["default"][c]) for c in chans)
