"""Editing a face's BRDF towards a population group of the database (Weyrich 2006, Sec. 8)."""

import math

import numpy as np
import pytest

from skin_model.edit.face_edit import EditRequest, edit_toward_group
from skin_model.edit.histograms import Histogram, barycentre
from skin_model.model.face_model import FaceModel
from skin_model.model.modulation import SubsurfaceParameters
from skin_model.stats.database import read_database, record_from_face_model, write_database
from skin_model.stats.group_target import group_target
from skin_model.stats.query import Query, parse_group

N = 64


def _normal_histogram(mu, sigma, n_bins=512):
    """Exact bin probabilities of N(mu, sigma^2) over +-6 sigma (from the error function)."""
    edges = np.linspace(mu - 6 * sigma, mu + 6 * sigma, n_bins + 1)
    cdf = np.array([0.5 * (1 + math.erf((e - mu) / (sigma * math.sqrt(2)))) for e in edges])
    return Histogram(edges, np.diff(cdf))


def _moments(h):
    centres = 0.5 * (h.edges[1:] + h.edges[:-1])
    p = h.to_vector()
    mean = float((p * centres).sum())
    return mean, float(np.sqrt((p * (centres - mean) ** 2).sum()))


def test_the_barycentre_of_two_normals_is_the_normal_of_their_mean_and_mean_deviation():
    # In 1-D the inverse CDFs of N(0, 1) and N(4, 3^2) average to that of N(2, 2^2)
    # (quantiles mu + sigma z are linear in mu and sigma).  Binning to 256 bins over
    # about 12 sigma moves the moments by under 1e-3 of sigma.
    h = barycentre([_normal_histogram(0.0, 1.0), _normal_histogram(4.0, 3.0)])
    mean, sd = _moments(h)
    assert mean == pytest.approx(2.0, abs=5e-3) and sd == pytest.approx(2.0, rel=5e-3)
    weighted = barycentre([_normal_histogram(0.0, 1.0), _normal_histogram(4.0, 3.0)], [3, 1])
    mean, sd = _moments(weighted)
    assert mean == pytest.approx(1.0, abs=5e-3) and sd == pytest.approx(1.5, rel=5e-3)
    with pytest.raises(ValueError, match="no histogram"):
        barycentre([])
    with pytest.raises(ValueError, match="weights"):
        barycentre([_normal_histogram(0.0, 1.0)], [1, 2])


def test_a_group_is_parsed_from_its_text_and_bad_text_is_named():
    q = parse_group("gender=f, age=20-40, skin_type=II")
    assert q == Query(gender="F", age_min_years=20, age_max_years=40, skin_type=2)
    assert q.describe() == "gender F, age 20-40, skin type II"
    assert parse_group("age=50-,condition=Cold") == Query(age_min_years=50, condition="cold")
    assert parse_group("skin-type=4").skin_type == 4
    for text, said in (("colour=red", "'colour' is not one of"), ("gender=x", "gender 'x'"),
                       ("skin_type=VII", "skin type 'VII'"), ("age=40-20", "backwards"),
                       ("age=old", "age 'old'"), ("gender=f,gender=m", "twice"),
                       ("", "the group is empty"), ("condition=wet", "condition 'wet'"),
                       ("gender", "key=value")):
        with pytest.raises(ValueError, match=said):
            parse_group(text)


def _labels():
    labels = np.full((N, N), -1, np.int32)
    labels[:, : N // 2] = 2
    labels[:, N // 2:] = 6
    return labels


def _model(m_left, m_right, spread, seed):
    g = np.random.default_rng(seed)
    normal = np.zeros((N, N, 3), np.float32)
    normal[..., 2] = 1
    m = np.where(_labels() == 2, m_left, m_right) + spread * g.standard_normal((N, N))
    rho = 0.1 + 0.01 * g.standard_normal((N, N))
    sub = SubsurfaceParameters(np.array([0.03, 0.1, 0.2]), np.array([1.1, 1.0, 0.9]),
                               np.array([0.55, 0.98, 1.55]), np.array([0.5, 0.4, 0.3]))
    return FaceModel(albedo=np.full((N, N, 3), 0.5, np.float32), normal=normal, micro_normal=normal,
                     brdf={"rho_s": rho.astype(np.float32), "m": m.astype(np.float32)},
                     brdf_model="torrance_sparrow", subsurface=sub)


def _database(folder):
    """Women of 25 and 35 with m of 0.20/0.40 and 0.30/0.50; a man with m of 0.60 everywhere."""
    records = [record_from_face_model(_model(0.2, 0.4, 0.01, 1), _labels(), subject="S0001",
                                      age_years=25, gender="F", skin_type=2),
               record_from_face_model(_model(0.3, 0.5, 0.03, 2), _labels(), subject="S0002",
                                      age_years=35, gender="F", skin_type=2),
               record_from_face_model(_model(0.6, 0.6, 0.02, 3), _labels(), subject="S0003",
                                      age_years=30, gender="M", skin_type=2)]
    return read_database(write_database(folder, records))


def test_a_face_moved_toward_a_group_takes_the_groups_typical_distribution_per_region(tmp_path):
    records = _database(tmp_path / "db")
    target = group_target(records, parse_group("gender=f,age=20-40,skin_type=II"),
                          "torrance_sparrow")
    assert target.members == ("S0001", "S0002")
    face = _model(0.45, 0.45, 0.02, 4)
    edited, report = edit_toward_group(face, target.histograms, EditRequest(brdf=True), _labels(),
                                       target.description, target.members)
    m = edited.brdf["m"]
    # The group's median is the mean of its members' medians, and its spread the mean of
    # theirs (0.02).  The members' 64-bin histograms span ~8 spreads, so binning moves the
    # median by well under 0.002.
    left, right = m[_labels() == 2], m[_labels() == 6]
    assert np.median(left) == pytest.approx(0.25, abs=2e-3)
    assert np.median(right) == pytest.approx(0.45, abs=2e-3)
    assert np.std(left) == pytest.approx(0.02, rel=0.05)        # ~5 % binning and sampling
    assert report.brdf_medians["group"]["m"][2] == pytest.approx(0.25, abs=2e-3)
    # Every texel keeps its rank: the spatial detail stays the face's own.
    assert np.array_equal(np.argsort(left), np.argsort(face.brdf["m"][_labels() == 2]))
    assert edited.provenance["edit"]["toward_group"] == "gender F, age 20-40, skin type II"
    assert edited.provenance["edit"]["group_subjects"] == ["S0001", "S0002"]
    np.testing.assert_array_equal(edited.albedo, face.albedo)
    assert edited.subsurface.to_dict() == face.subsurface.to_dict()
    # Half way (Matusik's interpolation with t = 0.5): the median moves half the distance.
    half, _ = edit_toward_group(face, target.histograms, EditRequest(brdf=True, brdf_weight=0.5,
                                                                     regions=(2,)), _labels())
    assert np.median(half.brdf["m"][_labels() == 2]) == pytest.approx(0.35, abs=3e-3)
    np.testing.assert_array_equal(half.brdf["m"][_labels() == 6], face.brdf["m"][_labels() == 6])


def test_an_empty_group_and_a_face_without_regions_are_refused_with_the_reason(tmp_path):
    records = _database(tmp_path / "db")
    with pytest.raises(ValueError, match=r"no subject of the 3 in the database is in the group "
                                         r"\(gender M, skin type V\)"):
        group_target(records, parse_group("gender=m,skin_type=V"), "torrance_sparrow")
    with pytest.raises(ValueError, match="fitted with torrance_sparrow, the face with blinn_phong"):
        group_target(records, parse_group("gender=m"), "blinn_phong")
    target = group_target(records, parse_group("gender=m"), "torrance_sparrow")
    face = _model(0.45, 0.45, 0.02, 4)
    with pytest.raises(ValueError, match="no region map"):
        edit_toward_group(face, target.histograms, EditRequest(brdf=True), None)
    with pytest.raises(ValueError, match="BRDF only"):
        edit_toward_group(face, target.histograms, EditRequest(brdf=True, colour=True), _labels())
    old = [type(r)(**{**r.__dict__, "parameter_histograms": {}}) for r in records]
    with pytest.raises(ValueError, match="build it again"):
        group_target(old, parse_group("gender=m"), "torrance_sparrow")
