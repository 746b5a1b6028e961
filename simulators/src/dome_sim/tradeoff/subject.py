"""A simulated subject with known truth for the trade study, captured as raw counts.

The truth machinery is bench/paper_scale.py's (Weyrich 2006, Eqs. 8, 10,
12): the head of :mod:`dome_sim.subjects.head` on a ``rows x cols`` grid,
the paper rig of :mod:`dome_sim.geodesic` (150 LEDs, 16 cameras), the
regions' Torrance-Sparrow parameters (:mod:`dome_sim.subjects.regions`), a
sample wherever LED and camera are within 80 degrees of the mesh normal and
face the true one.  Two things differ, so that the capture's knobs have
something to act on:

* the truth is a function of the position on the face, not a per-vertex
  draw, so that meshes of different density are judged against the same
  face (:func:`true_fields` at any point): albedo with a 12 mm texture of
  +-8 %, and the micro-geometry tilt of the true normal (1.5 degrees rms
  per axis, as paper_scale's default) as sinusoids of 5-9 mm period;
* each sample is a *raw count* per exposure: radiance
  ``L = f_r cos(n_true, w_i) K`` counts/s with ``K`` chosen so that the
  diffuse at normal incidence gives ~800 counts in 24 ms; Poisson electrons
  (4 per count), 1.5 counts read noise, black 64, 12 bit; highlights
  saturate the long exposure, grazing samples are dim in the short one.
  :func:`raw_samples` returns them; the study merges them with
  :func:`skin_model.merge_hdr` and divides by the mesh irradiance (Eq. 8).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from dome_sim.geodesic import paper_rig
from dome_sim.subjects.head import R0_MM, head_geometry
from dome_sim.subjects.regions import region_labels, region_means
from skin_model.brdf import fresnel_transmittance, torrance_sparrow
from skin_model.geometry.clean import clean_mesh
from skin_model.geometry.mesh import Mesh

COS_80 = float(np.cos(np.radians(80.0)))
BLACK, SATURATION, E_PER_COUNT, READ_NOISE = 64, 4095, 4.0, 1.5
COUNTS_PER_S = 2.0e5          # radiance scale K (module docstring)
ALBEDO_MEAN = np.array([0.62, 0.45, 0.36])
FRAME_RATE_HZ = 12.0          # the paper rig's camera frame rate: one LED and exposure per frame


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def face_coords(vertices: np.ndarray) -> np.ndarray:
    """Face coordinates (V, 2) mm of the head for any point of it (as bench/paper_scale.py)."""
    d = unit(vertices)
    return np.stack([R0_MM * np.arctan2(d[:, 0], d[:, 2]), R0_MM * np.arcsin(d[:, 1])], axis=1)


def true_fields(vertices: np.ndarray, mesh_normals: np.ndarray) -> dict:
    """The truth at points of the face: albedo (V, 3), rho_s, m (V,), true normal (V, 3), label (V,)."""
    xy = face_coords(vertices)
    x, y = xy[:, 0], xy[:, 1]
    labels = region_labels(xy).astype(np.int64)
    means = region_means()
    texture = 1.0 + 0.08 * np.sin(2 * np.pi * x / 12.0) * np.sin(2 * np.pi * y / 12.0)
    amp = np.radians(1.5) * np.sqrt(2.0)                  # sinusoid amplitude for 1.5 degrees rms per axis
    tilt = amp * np.stack([np.sin(2 * np.pi * (x / 7.0 + y / 9.0)), np.sin(2 * np.pi * (y / 6.0 - x / 8.0)),
                           np.sin(2 * np.pi * (x + y) / 5.0)], axis=1)
    return {"albedo": ALBEDO_MEAN * texture[:, None], "rho_s": means[labels, 0], "m": means[labels, 1],
            "normals": unit(mesh_normals + tilt), "labels": labels}


@dataclass(frozen=True)
class Subject:
    mesh: Mesh
    normals_mesh: np.ndarray
    truth: dict
    leds: np.ndarray          # (150, 3) mm
    cams: np.ndarray          # (16, 3) mm
    led_names: list
    cam_names: list


@lru_cache(maxsize=4)
def make_subject(rows: int, cols: int) -> Subject:
    """The head on a ``rows x cols`` grid with its truth, under the paper rig."""
    g = head_geometry(rows, cols)
    mesh, _ = clean_mesh(Mesh(g.vertices_mm, g.faces))
    rig = paper_rig(seed=0)
    n_mesh = mesh.vertex_normals()
    return Subject(mesh, n_mesh, true_fields(mesh.vertices, n_mesh),
                   np.array([l.position_mm for l in rig.leds], float),
                   np.array([c.position_mm for c in rig.cameras], float),
                   [l.channel for l in rig.leds], [c.name for c in rig.cameras])


def raw_samples(subject: Subject, led_idx: np.ndarray, s: int, e: int, exposures_s, rng):
    """Raw counts of vertices ``s:e`` under the LEDs ``led_idx``, in the store's ragged layout.

    Returns
    -------
    offsets : ndarray (e - s + 1,) int64
    slot : ndarray (S,) int64, ``camera * len(led_idx) + led`` increasing per vertex
    frames : ndarray (E, S, 1, 3) uint16, one raw frame per exposure (samples as pixels)
    irradiance : ndarray (S,), ``cos(n_mesh, w_i) K``: what Eq. 8 divides the merged radiance by
    """
    leds, cams = subject.leds[led_idx], subject.cams
    L = len(leds)
    p, n_mesh = subject.mesh.vertices[s:e], subject.normals_mesh[s:e]
    tr = subject.truth
    n_true = tr["normals"][s:e]
    wi = unit(leds[None] - p[:, None])
    wo = unit(cams[None] - p[:, None])
    ci_m = np.einsum("vj,vlj->vl", n_mesh, wi)[:, None, :]
    co_m = np.einsum("vj,vcj->vc", n_mesh, wo)[:, :, None]
    ci_t = np.einsum("vj,vlj->vl", n_true, wi)[:, None, :]
    co_t = np.einsum("vj,vcj->vc", n_true, wo)[:, :, None]
    seen = (ci_m > COS_80) & (co_m > COS_80) & (ci_t > 0) & (co_t > 0)
    v, c, l = np.nonzero(seen)
    ci, co = ci_t[v, 0, l], co_t[v, c, 0]
    ft = fresnel_transmittance(ci) * fresnel_transmittance(co)
    spec = torrance_sparrow(n_true[v], wi[v, l], wo[v, c], tr["rho_s"][s + v], tr["m"][s + v])
    f = tr["albedo"][s + v] / np.pi * ft[:, None] + spec[:, None]          # Eqs. 10, 12 on the true normal
    radiance = f * (ci * COUNTS_PER_S)[:, None]                              # counts/s
    frames = []
    for t in exposures_s:
        electrons = rng.poisson(radiance * t * E_PER_COUNT)
        counts = electrons / E_PER_COUNT + rng.normal(0.0, READ_NOISE, radiance.shape) + BLACK
        frames.append(np.clip(np.rint(counts), 0, SATURATION).astype(np.uint16))
    offsets = np.zeros(e - s + 1, np.int64)
    np.cumsum(np.bincount(v, minlength=e - s), out=offsets[1:])
    return offsets, (c * L + l).astype(np.int64), np.stack(frames)[:, :, None, :], ci_m[v, 0, l] * COUNTS_PER_S
