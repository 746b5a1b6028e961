"""``dome export``: each format written from a package, read back by its own library; bad requests refused."""

import json

import pytest

from dome_host.cli import main
from dome_host.errors import EXIT_USAGE
from skin_model.bench.render import synthetic_head, write_example

pytest.importorskip("mitsuba")


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export")
    package, calib = write_example(folder / "ex", synthetic_head(40, 64), 64)
    return folder, package, calib


def test_each_format_is_written_and_reads_back(example):
    folder, package, calib = example
    assert main(["export", str(package), "--to", "gltf", "--out", str(folder / "g")]) == 0
    assert main(["export", str(package), "--to", "usd", "--out", str(folder / "u")]) == 0
    assert main(["export", str(package), "--to", "mitsuba", "--calibration", str(calib),
                 "--out", str(folder / "m")]) == 0
    import pygltflib
    from pxr import Usd
    from skin_model.export.mitsuba_render import render_mitsuba_view
    assert pygltflib.GLTF2().load(str(folder / "g" / "face.glb")).meshes[0].primitives[0].indices is not None
    assert Usd.Stage.Open(str(folder / "u" / "face.usda")).GetPrimAtPath("/Face/face").IsValid()
    doc = json.loads((folder / "m" / "export.json").read_text())
    assert sorted(doc["scenes"]) == ["0", "1", "2", "3", "4"] and doc["sensors"] == ["cam00"]
    image = render_mitsuba_view(folder / "m", "cam00", 1, width=32, spp=2)
    assert image.shape == (32, 32, 3) and image.max() > 0


def test_bad_requests_are_refused_and_nothing_is_overwritten(example, capsys):
    folder, package, calib = example
    assert main(["export", str(package), "--to", "mitsuba", "--out", str(folder / "m2")]) == EXIT_USAGE
    assert "--calibration" in capsys.readouterr().err
    (folder / "taken").mkdir()
    assert main(["export", str(package), "--to", "gltf", "--out", str(folder / "taken")]) == EXIT_USAGE
    assert not (folder / "m2").exists() and not any((folder / "taken").iterdir())
