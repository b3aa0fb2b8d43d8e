"""Procedural non-convex meshes for the flying and rooms families: blobs and tori.

Faces are wound counter-clockwise seen from outside (outward normals), which MuJoCo needs
for shading and back-face culling; :func:`outward_faces` fixes the winding per face.
"""

from __future__ import annotations

import numpy as np

__all__ = ["blob_mesh", "torus_mesh", "outward_faces"]


def outward_faces(vertices: np.ndarray, faces: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Flip faces whose normal points towards ``inside`` (M, 3) (a point inside per face)."""
    v = vertices[faces]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    out = v.mean(axis=1) - inside
    flip = np.einsum("ij,ij->i", n, out) < 0
    faces = faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return faces


def _grid_faces(rows: int, cols: int, wrap_rows: bool) -> np.ndarray:
    f = []
    for i in range(rows if wrap_rows else rows - 1):
        for j in range(cols):
            a, b = i * cols + j, i * cols + (j + 1) % cols
            c, d = ((i + 1) % rows) * cols + (j + 1) % cols, ((i + 1) % rows) * cols + j
            f += [(a, b, c), (a, c, d)]
    return np.array(f, np.int64)


def blob_mesh(rng: np.random.Generator, radius: float, n_lat: int = 14, n_lon: int = 24) -> tuple[np.ndarray, np.ndarray, dict]:
    """A star-shaped blob: a sphere whose radius varies with random low-order waves.

    Returns:
        (vertices (N, 3) metres, faces (M, 3), choices).
    """
    k = int(rng.integers(2, 6))
    amp = rng.uniform(0.1, 0.45, k)
    fa, fb = rng.integers(1, 5, k), rng.integers(1, 5, k)
    ph = rng.uniform(0, 2 * np.pi, (k, 2))
    th = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    lo = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    T, L = np.meshgrid(th, lo, indexing="ij")
    r = 1.0 + sum(amp[i] * np.sin(fa[i] * T + ph[i, 0]) * np.cos(fb[i] * L + ph[i, 1]) for i in range(k))
    r = np.clip(r, 0.35, None)
    rt, rb = float(r[0].mean()), float(r[-1].mean())  # poles: the mean of their neighbouring rings
    scale = radius / max(float(r.max()), rt, rb)  # the blob fits a sphere of ``radius``
    r, rt, rb = r * scale, rt * scale, rb * scale
    ring = np.stack([r * np.sin(T) * np.cos(L), r * np.sin(T) * np.sin(L), r * np.cos(T)], -1).reshape(-1, 3)
    verts = np.concatenate([ring, [[0, 0, rt], [0, 0, -rb]]])
    faces = list(_grid_faces(n_lat - 1, n_lon, wrap_rows=False))
    top, bot = len(ring), len(ring) + 1
    last = (n_lat - 2) * n_lon
    for j in range(n_lon):
        faces.append((top, (j + 1) % n_lon, j))
        faces.append((bot, last + j, last + (j + 1) % n_lon))
    faces = np.array(faces, np.int64)
    faces = outward_faces(verts, faces, np.zeros((len(faces), 3)))
    return verts, faces, {"waves": k, "amplitude": [round(float(a), 4) for a in amp]}


def torus_mesh(rng: np.random.Generator, radius: float, n_u: int = 24, n_v: int = 12) -> tuple[np.ndarray, np.ndarray, dict]:
    """A torus of outer radius ``radius`` with a random tube ratio (a ring or a donut)."""
    ratio = float(rng.uniform(0.15, 0.45))
    R, rr = radius / (1 + ratio), radius * ratio / (1 + ratio)
    u = np.linspace(0, 2 * np.pi, n_u, endpoint=False)
    v = np.linspace(0, 2 * np.pi, n_v, endpoint=False)
    U, V = np.meshgrid(u, v, indexing="ij")
    verts = np.stack([(R + rr * np.cos(V)) * np.cos(U), (R + rr * np.cos(V)) * np.sin(U), rr * np.sin(V)], -1).reshape(-1, 3)
    faces = _grid_faces(n_u, n_v, wrap_rows=True)
    c = verts[faces].mean(axis=1)
    ang = np.arctan2(c[:, 1], c[:, 0])
    core = np.stack([R * np.cos(ang), R * np.sin(ang), np.zeros_like(ang)], 1)
    return verts, outward_faces(verts, faces, core), {"tube_ratio": round(ratio, 4)}
