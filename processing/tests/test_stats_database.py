"""The reflectance database: records from face models, files for other researchers, queries."""

import csv

import numpy as np
import pytest

from skin_model.model.face_model import FaceModel
from skin_model.model.modulation import SubsurfaceParameters
from skin_model.stats.database import read_database, record_from_face_model, write_database
from skin_model.stats.query import Query, select, summarise

N = 64


def _model(rho, m, albedo=0.5):
    normal = np.zeros((N, N, 3), np.float32)
    normal[..., 2] = 1
    sub = SubsurfaceParameters(np.array([0.03, 0.1, 0.2]), np.array([1.1, 1.0, 0.9]),
                               np.array([0.55, 0.98, 1.55]), np.array([albedo] * 3))
    return FaceModel(albedo=np.full((N, N, 3), albedo, np.float32), normal=normal,
                     micro_normal=normal, brdf={"rho_s": rho, "m": m},
                     brdf_model="torrance_sparrow", subsurface=sub)


def _regions():
    labels = np.full((N, N), -1, np.int32)
    labels[:, : N // 2] = 2           # forehead
    labels[:, N // 2:] = 6            # nose
    return labels


def test_a_record_holds_per_region_medians_histograms_and_samples():
    rho = np.where(_regions() == 2, 0.1, 0.2).astype(np.float32)
    rho[0, 0] = np.nan                                   # a hole in the map is ignored
    rec = record_from_face_model(_model(rho, np.full((N, N), 0.3, np.float32)), _regions(),
                                 subject="S0007", age_years=34, gender="F", skin_type=3)
    assert rec.parameter(2, "rho_s") == pytest.approx(0.1)
    assert rec.parameter(6, "rho_s") == pytest.approx(0.2)
    assert np.isnan(rec.parameter(9, "rho_s"))
    assert sum(rec.albedo_histograms["2"]["counts"][0]) == N * N // 2
    assert len(rec.samples["6"]) == 500 and rec.samples["6"][0] == pytest.approx([0.2, 0.3])
    with pytest.raises(ValueError, match="condition"):
        record_from_face_model(_model(rho, rho), None, subject="S0001", condition="rainy")


def test_the_database_round_trips_and_exports_csv(tmp_path):
    recs = [record_from_face_model(_model(np.full((N, N), r, np.float32),
                                          np.full((N, N), 0.3, np.float32)), _regions(),
                                   subject=f"S000{i}", age_years=20 + 10 * i,
                                   gender="MF"[i % 2], skin_type=2 + i)
            for i, r in enumerate((0.1, 0.2, 0.3))]
    write_database(tmp_path / "db", recs)
    back = read_database(tmp_path / "db")
    assert [r.subject for r in back] == ["S0000", "S0001", "S0002"]
    assert back[1].parameter(6, "rho_s") == pytest.approx(0.2)
    rows = list(csv.DictReader(open(tmp_path / "db" / "regions.csv")))
    assert len(rows) == 3 * 2 * 2 and rows[0]["parameter"] in ("rho_s", "m")
    with pytest.raises(FileExistsError):
        write_database(tmp_path / "db", recs)
    group = summarise(select(back, Query(age_min_years=25)))
    assert group["n"] == 2
    assert group["regions"]["2"]["rho_s"]["mean"] == pytest.approx(0.25)
    assert group["regions"]["2"]["rho_s"]["se"] == pytest.approx(0.05)
    assert sum(group["albedo_histograms"]["2"]["density"][0]) == pytest.approx(1.0)
    assert summarise(select(back, Query(gender="F", skin_type=6)))["n"] == 0


def _assert_same(a, b, where="$"):
    """Equal JSON trees, floats to 1e-12 relative (a vectorised mean rounds differently)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), (where, list(a), list(b))
        for k in a:
            _assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, float):
        assert b == pytest.approx(a, rel=1e-12, abs=1e-300), where
    else:
        assert a == b, (where, a, b)


def test_the_index_the_browser_queries_answers_as_the_plain_summary_does():
    from skin_model.stats.database import SubjectRecord
    from skin_model.stats.query import GroupIndex

    g = np.random.default_rng(5)
    records = []
    for i in range(40):
        regions = {str(r): {p: {"median": float(g.normal(0.3, 0.05)), "iqr": 0.01, "n": 9}
                            for p in ("rho_s", "m", "k")[: 1 + i % 3]}
                   for r in range(1, 11) if (i + r) % 7}              # some regions missing
        if i % 5 == 0:
            regions.setdefault("3", {})["m"] = {"median": float("nan"), "iqr": 0.0, "n": 0}
        hist = {str(r): {"edges": np.linspace(0, 1, 65).tolist(),
                         "counts": g.integers(0, 9, (3, 64)).tolist()}
                for r in range(1, 11) if (i * r) % 4} if i % 6 else {}
        records.append(SubjectRecord(
            subject=f"S{i:04d}", age_years=float(g.uniform(18, 70)), gender="MF"[i % 2],
            skin_type=2 + i % 5, regions=regions, albedo_histograms=hist,
            sigma_a=None if i % 4 == 0 else g.random(3).tolist(), sigma_s_prime=g.random(3).tolist(),
            sigma_tr=g.random(3).tolist()))
    index = GroupIndex(records)
    for q in (Query(), Query(gender="F"), Query(gender="M", skin_type=4), Query(skin_type=2),
              Query(age_min_years=30, age_max_years=45), Query(skin_type=9),
              Query(gender="F", skin_type=3, age_max_years=25)):
        _assert_same(summarise(select(records, q)), index.summarise(q))
