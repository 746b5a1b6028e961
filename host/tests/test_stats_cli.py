"""``dome stats``: a database from a store's processed subjects, the report, and group queries."""

import json

import numpy as np

from dome_host.catalog import Catalog
from dome_host.cli import main
from skin_model.model.face_model import FaceModel, write_face_model
from skin_model.model.modulation import SubsurfaceParameters

N = 32


def _processed_session(store, catalog, code, st, gender, age, rho):
    catalog.add_subject(code, skin_type=st, gender=gender, age_years=age)
    folder = store / f"sub-{code}" / "ses-20261217T100000"
    normal = np.zeros((N, N, 3), np.float32)
    normal[..., 2] = 1
    sub = SubsurfaceParameters(np.array([0.03, 0.1, 0.2]), np.array([1.1, 1.0, 0.9]),
                               np.array([0.55, 0.98, 1.55]), np.array([0.5, 0.4, 0.3]))
    rng = np.random.default_rng(len(code) + age)
    model = FaceModel(albedo=np.full((N, N, 3), 0.5, np.float32), normal=normal,
                      micro_normal=normal,
                      brdf={"rho_s": (rho + 0.01 * rng.standard_normal((N, N))).astype(np.float32),
                            "m": (0.3 + 0.01 * rng.standard_normal((N, N))).astype(np.float32)},
                      brdf_model="torrance_sparrow", subsurface=sub,
                      provenance={"fiber_sigma_tr_per_mm": {"forehead": [0.55, 0.98, 1.55]}})
    write_face_model(folder / "derivatives" / "skin_model-1" / "face_model", model)
    catalog.add_session({"uid": f"uid-{code}", "subject": code, "time": "2026-12-17T10:00:00Z",
                         "status": "complete"}, folder)
    return folder


def test_build_report_and_query_from_a_store(tmp_path, capsys):
    store = tmp_path / "store"
    store.mkdir()
    catalog = Catalog(store)
    for i in range(12):
        _processed_session(store, catalog, f"S{i:04d}", 2 + i % 5, "MF"[i % 2], 20 + 3 * i,
                           0.1 + 0.02 * (i % 5))
    catalog.add_subject("S0999")                          # a subject never processed
    assert main(["stats", "build", "--store", str(store), "--out", str(tmp_path / "db")]) == 0
    out = capsys.readouterr().out
    assert "12 subjects" in out and "skipped S0999" in out
    assert main(["stats", "report", str(tmp_path / "db"), "--out", str(tmp_path / "rep"),
                 "--bootstrap", "50"]) == 0
    analysis = json.loads((tmp_path / "rep" / "analysis.json").read_text())
    assert analysis["subjects"] == 12
    assert analysis["table1_sigma_tr"]["forehead"]["n"] == 12
    assert "<svg" in (tmp_path / "rep" / "report.html").read_text()
    capsys.readouterr()
    assert main(["stats", "query", str(tmp_path / "db"), "--gender", "F"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["n"] == 6
    assert main(["stats", "report", str(tmp_path), "--out", str(tmp_path / "x")]) == 3
