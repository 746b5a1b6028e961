"""The report's Fig. 7 section says why it is missing when the run's package cannot be rendered.

(The section itself was run on a processed 10-LED session: docs/rendering.md.)"""

from pathlib import Path

import numpy as np

from dome_sim.demo.fig7 import fig7_html
from skin_model.model import FaceModel, average_albedo, subsurface_from_albedo, write_face_model


def test_no_package_and_no_mesh_are_said(tmp_path):
    assert "No face model package" in fig7_html(tmp_path, tmp_path, {}, tmp_path)
    a = np.full((4, 4, 3), 0.5)
    n = np.zeros((4, 4, 3))
    n[..., 2] = 1
    write_face_model(tmp_path / "face_model", FaceModel(a, n, n, {}, "torrance_sparrow",
                                                        subsurface_from_albedo(average_albedo(a))))
    assert "has no mesh" in fig7_html(tmp_path, tmp_path, {}, Path(tmp_path))
