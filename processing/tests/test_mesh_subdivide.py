"""Loop subdivision (Loop 1987): counts, smoothness, boundary rules, partial steps, paper scale."""

import resource
import time

import numpy as np

from skin_model.geometry.clean import edge_topology
from skin_model.geometry.mesh import Mesh
from skin_model.geometry.subdivide import loop_step, partial_loop_step, subdivide_to


def icosahedron():
    t = (1 + 5**0.5) / 2
    v = np.array([(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
                  (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)], float)
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5),
         (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    return Mesh(v / np.linalg.norm(v, axis=1, keepdims=True), np.array(f, np.int64))


def plane(n=8):
    x, y = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    v = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    k = np.arange(n * n).reshape(n, n)
    a, b, c, d = k[:-1, :-1], k[:-1, 1:], k[1:, :-1], k[1:, 1:]
    return Mesh(v, np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3),
                                   np.stack([a, d, c], -1).reshape(-1, 3)]).astype(np.int64))


def test_full_step_counts_and_closed_manifold():
    m = icosahedron()
    s = loop_step(m)
    assert len(s.vertices) == 12 + 30 and len(s.faces) == 80
    assert np.all(edge_topology(s.faces, len(s.vertices))[2] == 2)          # still closed


def test_sphere_limit_converges_inside_the_control_mesh():
    # the limit of an icosahedron is not a sphere (valence-5 vertices pull in ~1%), but the
    # steps converge to it: the radius spread settles
    m, spreads = icosahedron(), []
    for _ in range(4):
        m = loop_step(m)
        r = np.linalg.norm(m.vertices, axis=1)
        spreads.append(r.max() / r.min() - 1)
    assert abs(spreads[-1] - spreads[-2]) < 0.2 * spreads[-1] and spreads[-1] < 0.02
    assert 0.65 < np.linalg.norm(m.vertices, axis=1).mean() < 1.0         # approximating: shrinks inside


def test_boundary_rules_keep_a_plane_flat_and_its_border_on_the_border():
    m = plane()
    s = loop_step(loop_step(m))
    assert np.allclose(s.vertices[:, 2], 0.0)
    lo, hi = m.vertices[:, :2].min(0), m.vertices[:, :2].max(0)
    assert np.all(s.vertices[:, :2] >= lo - 1e-12) and np.all(s.vertices[:, :2] <= hi + 1e-12)
    # an affine function is reproduced by Loop's rules (affine invariance): interior regular vertices stay put
    inner = np.all((m.vertices[:, :2] > lo + 1) & (m.vertices[:, :2] < hi - 1), axis=1)
    assert np.allclose(loop_step(m).vertices[:len(m.vertices)][inner], m.vertices[inner])


def test_partial_step_is_conforming_and_hits_the_count():
    m = loop_step(icosahedron())
    s = partial_loop_step(m, 50)
    count = edge_topology(s.faces, len(s.vertices))[2]
    assert np.all(count == 2)                                   # closed: no T-junctions, no cracks
    assert 50 <= len(s.vertices) - len(m.vertices) <= 80
    area = np.linalg.norm(np.cross(s.vertices[s.faces[:, 1]] - s.vertices[s.faces[:, 0]],
                                   s.vertices[s.faces[:, 2]] - s.vertices[s.faces[:, 0]]), axis=1)
    assert area.min() > 0


def test_subdivide_to_paper_scale_in_seconds_and_bounded_memory():
    # 40k triangles (the paper's scanner output) to ~800k vertices (the paper: 700k-900k)
    n = 142
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    v = np.stack([80 * x.ravel(), 80 * y.ravel(), 10 * np.exp(-(x**2 + y**2)).ravel()], axis=1)
    grid = plane(n)
    mesh = Mesh(v, grid.faces)
    assert abs(len(mesh.faces) - 40_000) < 300
    t0 = time.perf_counter()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    s = subdivide_to(mesh, 800_000)
    elapsed = time.perf_counter() - t0
    assert abs(len(s.vertices) - 800_000) < 8_000
    assert edge_topology(s.faces, len(s.vertices))[2].max() <= 2
    assert elapsed < 60.0                                      # ~2 s on the 2-core dev machine
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0) / 1024
    assert grown_mb < 2000                                     # ~400 MB measured
