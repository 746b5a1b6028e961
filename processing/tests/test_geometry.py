import numpy as np
import pytest

from skin_model.geometry.camera import PinholeCamera, bilinear_sample
from skin_model.geometry.mesh import Mesh, MeshError, read_obj, write_obj
from skin_model.geometry.visibility import visible_from


def _camera():
    R = np.eye(3)
    return PinholeCamera("c", K=np.array([[100.0, 0, 31.5], [0, 100.0, 23.5], [0, 0, 1]]), R=R,
                         t_mm=np.array([0.0, 0.0, 500.0]), width=64, height=48)


def test_projection_and_pixel_rays_agree():
    cam = _camera()
    rays = cam.pixel_rays()
    pts = cam.center_mm + 700.0 * rays[[5, 30], [7, 50]]
    uv, z = cam.project(pts)
    np.testing.assert_allclose(uv, [[7, 5], [50, 30]], atol=1e-9)


def test_bilinear_sampling_is_exact_on_a_linear_ramp_and_nan_outside():
    img = np.add.outer(np.arange(10.0), 2 * np.arange(12.0))     # value = v + 2u
    uv = np.array([[3.25, 4.5], [0.0, 0.0], [11.0, 9.0], [-0.5, 2.0]])
    out = bilinear_sample(img, uv)
    np.testing.assert_allclose(out[:3], [4.5 + 6.5, 0.0, 9.0 + 22.0])
    assert np.isnan(out[3])


def _cube_sphere(n=3):
    from itertools import product
    v, f = [], []
    # two unit-ish spheres (icosahedron is enough): one occludes the other
    t = (1 + 5 ** 0.5) / 2
    base = np.array([(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
                     (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)], float)
    base /= np.linalg.norm(base, axis=1)[:, None]
    faces = np.array([(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
                      (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
                      (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)])
    return base, faces


def test_a_vertex_behind_another_object_is_not_visible():
    v, f = _cube_sphere()
    near = Mesh(v * 15 + [0, 0, 60], f)       # a small ball between the eye and the big one
    far = Mesh(v * 20, f)
    mesh = Mesh(np.vstack([near.vertices, far.vertices]), np.vstack([near.faces, far.faces + len(v)]))
    normals = mesh.vertex_normals()
    eye = np.array([0.0, 0.0, 500.0])
    vis = visible_from(mesh, normals, eye)
    front_of_far = len(v) + int(np.argmax(far.vertices[:, 2]))
    front_of_near = int(np.argmax(near.vertices[:, 2]))
    assert vis[front_of_near]
    assert not vis[front_of_far]          # hidden by the near ball
    back_of_near = int(np.argmin(near.vertices[:, 2]))
    assert not vis[back_of_near]          # faces away


def test_obj_round_trip_and_bad_meshes(tmp_path):
    v, f = _cube_sphere()
    write_obj(tmp_path / "m.obj", Mesh(v, f))
    m = read_obj(tmp_path / "m.obj")
    np.testing.assert_allclose(m.vertices, v, atol=1e-6)
    assert np.array_equal(m.faces, f)
    (tmp_path / "nofaces.obj").write_text("v 0 0 0\nv 1 0 0\n")
    with pytest.raises(MeshError, match="no faces"):
        read_obj(tmp_path / "nofaces.obj")
    (tmp_path / "dangling.obj").write_text("v 0 0 0\nf 1 2 3\n")
    with pytest.raises(MeshError, match="missing vertices"):
        read_obj(tmp_path / "dangling.obj")
