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


def test_build_takes_the_subject_facts_the_session_recorded_at_capture(tmp_path, capsys):
    from skin_model.stats.database import read_database

    store = tmp_path / "store"
    store.mkdir()
    catalog = Catalog(store)
    recorded = _processed_session(store, catalog, "S0001", "II", "M", 30, 0.1)
    (recorded / "session.json").write_text(json.dumps(
        {"uid": "uid-S0001", "subject": "S0001", "subject_at_capture": {
            "condition": "cold", "age_years": 34, "gender": "F", "skin_type": 3}}))
    _processed_session(store, catalog, "S0002", "iv", "f", 51, 0.1)       # the catalog's only
    processed = _processed_session(store, catalog, "S0003", None, None, 40, 0.1)
    (processed / "session.json").write_text(json.dumps(
        {"uid": "uid-S0003", "subject": "S0003", "subject_at_capture": {
            "condition": None, "age_years": None, "gender": "M", "skin_type": None}}))
    assert main(["stats", "build", "--store", str(store), "--out", str(tmp_path / "db")]) == 0
    out = capsys.readouterr().out
    assert "the session records skin type III, the catalog II" in out
    assert "the session records gender F, the catalog M" in out
    by_id = {r.subject: r for r in read_database(tmp_path / "db")}
    s1, s2, s3 = by_id["S0001"], by_id["S0002"], by_id["S0003"]
    assert (s1.condition, s1.age_years, s1.gender, s1.skin_type) == ("cold", 34, "F", 3)
    assert (s2.condition, s2.age_years, s2.gender, s2.skin_type) == ("normal", 51, "F", 4)
    assert (s3.condition, s3.age_years, s3.gender, s3.skin_type) == ("normal", 40, "M", None)


def test_build_reads_the_fiber_sites_the_subsurface_stage_records():
    from dome_host.store.reflectance_database import fiber_sites

    provenance = {"subsurface": {"model": "pbd", "sigma_tr_source": "population", "sites": {
        "forehead": {"pbd": [0.5, 0.9, 1.4], "dipole": [0.6, 1.0, 1.5]},
        "neck": {"dipole": [0.7, 1.1, 1.6]}}}}
    assert fiber_sites(provenance) == {"forehead": [0.5, 0.9, 1.4]}
    assert fiber_sites({"fiber_sigma_tr_per_mm": {"cheek": [1, 2, 3]}}) == {"cheek": [1, 2, 3]}


def test_build_refuses_a_catalog_skin_type_that_is_not_fitzpatrick(tmp_path, capsys):
    store = tmp_path / "store"
    store.mkdir()
    _processed_session(store, Catalog(store), "S0001", "VIII", "M", 30, 0.1)
    assert main(["stats", "build", "--store", str(store), "--out", str(tmp_path / "db")]) == 3
    assert "skin type 'VIII'" in capsys.readouterr().err
    assert not (tmp_path / "db").exists()
