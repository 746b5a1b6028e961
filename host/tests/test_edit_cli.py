"""``dome edit``: a new face model folder with another face's properties, the source untouched."""

import json

import numpy as np

from dome_host.cli import main
from skin_model.edit.region_map import write_region_map
from skin_model.model.face_model import FaceModel, read_face_model, write_face_model
from skin_model.model.modulation import SubsurfaceParameters

N = 128


def _model(folder, seed, rho, regions=True):
    g = np.random.default_rng(seed)
    albedo = (np.array([0.6, 0.45, 0.35]) * (1 + 0.05 * g.standard_normal((N, N, 3))))
    normal = np.zeros((N, N, 3), np.float32)
    normal[..., 2] = 1
    sub = SubsurfaceParameters(np.array([0.03, 0.1, 0.2]), np.array([1.1, 1.0, 0.9]),
                               np.array([0.55, 0.98, 1.55]), np.array([0.6, 0.45, 0.35]))
    model = FaceModel(albedo=albedo, normal=normal, micro_normal=normal,
                      brdf={"rho_s": np.full((N, N), rho, np.float32) + 0.01 * g.random((N, N)),
                            "m": np.full((N, N), 0.3, np.float32)},
                      brdf_model="torrance_sparrow", subsurface=sub,
                      provenance={"subject": f"S000{seed}"})
    write_face_model(folder, model)
    if regions:
        labels = np.zeros((N, N), np.int64)
        labels[:, N // 2:] = 6
        write_region_map(folder, labels)
    return model


def test_edit_writes_a_new_model_with_the_other_brdf_in_the_chosen_region(tmp_path, capsys):
    a, b = _model(tmp_path / "a", 1, 0.1), _model(tmp_path / "b", 2, 0.3)
    out = tmp_path / "edited"
    code = main(["--json", "edit", str(tmp_path / "a"), "--from", str(tmp_path / "b"),
                 "--brdf", "--regions", "6", "--out", str(out)])
    assert code == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["ok"] and doc["output"] == str(out)
    edited = read_face_model(out)
    left, right = edited.brdf["rho_s"][:, : N // 2], edited.brdf["rho_s"][:, N // 2:]
    np.testing.assert_array_equal(left, a.brdf["rho_s"][:, : N // 2])   # region 0 untouched
    assert abs(float(np.median(right)) - float(np.median(b.brdf["rho_s"][:, N // 2:]))) < 1e-3
    assert edited.subsurface.to_dict() == a.subsurface.to_dict()
    assert (out / "preview_before.png").stat().st_size > 0 and (out / "preview_after.png").exists()
    np.testing.assert_array_equal(read_face_model(tmp_path / "a").brdf["rho_s"], a.brdf["rho_s"])


def test_edit_never_overwrites_and_names_what_is_wrong(tmp_path, capsys):
    _model(tmp_path / "a", 1, 0.1, regions=False)
    _model(tmp_path / "b", 2, 0.3, regions=False)
    (tmp_path / "taken").mkdir()
    args = ["edit", str(tmp_path / "a"), "--from", str(tmp_path / "b"), "--brdf"]
    assert main([*args, "--out", str(tmp_path / "taken")]) == 2
    assert "never overwrites" in capsys.readouterr().err
    assert main([*args, "--regions", "6", "--out", str(tmp_path / "x")]) == 3
    assert "no region map" in capsys.readouterr().err
    assert main(["edit", str(tmp_path), "--from", str(tmp_path / "b"), "--brdf",
                 "--out", str(tmp_path / "y")]) == 3
    assert "not a face model folder" in capsys.readouterr().err
    assert main([*args[:4], "--out", str(tmp_path / "z")]) == 2       # nothing asked
    assert not (tmp_path / "x").exists() and not (tmp_path / "z").exists()


def test_the_edited_package_has_the_format_and_files_of_the_source(tmp_path, capsys):
    _model(tmp_path / "a", 1, 0.1)
    _model(tmp_path / "b", 2, 0.3)
    out = tmp_path / "edited"
    assert main(["edit", str(tmp_path / "a"), "--from", str(tmp_path / "b"), "--brdf",
                 "--out", str(out)]) == 0
    assert "dome render" in capsys.readouterr().out
    source_files = {p.name for p in (tmp_path / "a").iterdir()}
    assert {p.name for p in out.iterdir()} == source_files | {"preview_before.png",
                                                              "preview_after.png"}
    assert (out / "regions.exr").read_bytes() == (tmp_path / "a" / "regions.exr").read_bytes()
    before = json.loads((tmp_path / "a" / "model.json").read_text())
    after = json.loads((out / "model.json").read_text())
    assert {k: v for k, v in after.items() if k != "provenance"} == \
        {k: v for k, v in before.items() if k != "provenance"}
    assert after["provenance"]["subject"] == before["provenance"]["subject"]
    read_face_model(out)


def _group_database(tmp_path):
    from skin_model.stats.database import record_from_face_model, write_database
    labels = np.zeros((N, N), np.int64)
    labels[:, N // 2:] = 6
    records = []
    for i, (gender, age, rho) in enumerate((("F", 25, 0.30), ("F", 35, 0.34), ("M", 30, 0.6))):
        model = _model(tmp_path / f"member{i}", 10 + i, rho)
        records.append(record_from_face_model(model, labels, subject=f"S01{i:02d}", age_years=age,
                                              gender=gender, skin_type=2))
    return write_database(tmp_path / "db", records)


def test_edit_toward_a_group_moves_the_brdf_to_the_groups_and_refuses_an_empty_group(tmp_path,
                                                                                      capsys):
    a = _model(tmp_path / "a", 1, 0.1)
    db = _group_database(tmp_path)
    out = tmp_path / "edited"
    code = main(["--json", "edit", str(tmp_path / "a"), "--toward-group",
                 "gender=f,age=20-40,skin_type=II", "--db", str(db), "--brdf", "--regions", "6",
                 "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "gender F, age 20-40, skin type II: 2 subjects" in text
    edited = read_face_model(out)
    right = edited.brdf["rho_s"][:, N // 2:]
    # The two women's rho_s are 0.30 and 0.34 plus uniform 0-0.01: the group's median is
    # their mean, 0.325, to a 64-bin histogram's resolution (0.01 / 64).
    assert abs(float(np.median(right)) - 0.325) < 1e-3
    np.testing.assert_array_equal(edited.brdf["rho_s"][:, : N // 2], a.brdf["rho_s"][:, : N // 2])
    assert edited.provenance["edit"]["group_subjects"] == ["S0100", "S0101"]
    base = ["edit", str(tmp_path / "a"), "--brdf", "--db", str(db)]
    assert main([*base, "--toward-group", "gender=m,skin_type=V", "--out", str(tmp_path / "x")]) == 3
    err = capsys.readouterr().err
    assert "no subject of the 3 in the database is in the group (gender M, skin type V)" in err
    assert "nothing was written" in err
    assert main([*base, "--toward-group", "hair=red", "--out", str(tmp_path / "x")]) == 2
    assert "'hair' is not one of" in capsys.readouterr().err
    assert main([*base, "--toward-group", "gender=f", "--texture", "--out", str(tmp_path / "x")]) == 2
    assert "BRDF only" in capsys.readouterr().err
    assert main(["edit", str(tmp_path / "a"), "--brdf", "--toward-group", "gender=f",
                 "--out", str(tmp_path / "x")]) == 2
    assert "--db" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
