"""Visual meshes for the simulated camera: COLLADA (DAE) to OBJ, simplified and cached on disk.

MuJoCo does not read COLLADA, the format of the Baxter meshes shipped by
``example-robot-data``.  At load time each DAE file is read with assimp (through
``coal``, which pinocchio already depends on: the same loader, so the same
vertices, node transforms and units as the controller's own visual model), scaled
by the URDF's ``scale``, simplified by vertex clustering to a triangle budget
(the Baxter meshes have ~300 k triangles, far more than a depth camera resolves
-- at 2 m one pixel of a 320x240 Kinect covers ~7 mm -- and a CPU rasteriser
(Mesa llvmpipe) spends ~0.1 ms per 1000 triangles), and written as a Wavefront
OBJ into the cache folder.  The next load reads the cached file.

The cache folder is ``$WBC_CACHE_DIR``, else ``$XDG_CACHE_HOME/wbc``, else
``~/.cache/wbc``; meshes go to ``<cache>/meshes/``.  A cached file is named by a
hash of the source file's bytes, the scale, the triangle budget and the
converter version, so a changed source or setting never reuses a stale file.  Files are
written atomically (temporary file + rename), so parallel test workers may
share the cache.

All lengths are in metres, in the mesh's own (link visual) frame.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: bump when the conversion changes, to invalidate every cached mesh
CONVERTER_VERSION = 2


def cache_dir() -> Path:
    """The wbc cache folder (created on demand): see the module docstring."""
    env = os.environ.get("WBC_CACHE_DIR")
    if env:
        base = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "wbc"
    return base


@dataclass(frozen=True)
class TriMesh:
    """An indexed triangle mesh: ``vertices`` (V, 3) in m, ``faces`` (F, 3) int."""

    vertices: np.ndarray
    faces: np.ndarray


def load_mesh(path: str | Path, scale: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> TriMesh:
    """Read any mesh format assimp knows (DAE, STL, OBJ, ...) into a :class:`TriMesh`."""
    import coal

    g = coal.MeshLoader().load(str(path), np.asarray(scale, dtype=float))
    V = np.asarray(g.vertices(), dtype=float).reshape(-1, 3)
    F = np.empty((g.num_tris, 3), dtype=np.int64)
    for i in range(g.num_tris):
        t = g.tri_indices(i)
        F[i] = (t[0], t[1], t[2])
    return TriMesh(V, F)


def simplify(mesh: TriMesh, cell: float) -> TriMesh:
    """Vertex clustering: merge vertices that fall in the same ``cell``-metre voxel.

    Each cluster becomes its mean vertex; triangles that collapse (two corners in
    one cell) and duplicates are dropped.  Surfaces keep their place to within
    ``cell * sqrt(3) / 2``.  ``cell <= 0`` returns the mesh unchanged.
    """
    if cell <= 0.0 or len(mesh.faces) == 0:
        return mesh
    keys = np.floor(mesh.vertices / cell).astype(np.int64)
    _, inv, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    V = np.zeros((len(counts), 3))
    np.add.at(V, inv, mesh.vertices)
    V /= counts[:, None]
    F = inv[mesh.faces]
    keep = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
    F = F[keep]
    if len(F) == 0:
        return TriMesh(mesh.vertices, mesh.faces)   # too small for the grid: keep it whole
    # drop duplicate triangles (same corners, any order)
    _, first = np.unique(np.sort(F, axis=1), axis=0, return_index=True)
    F = F[np.sort(first)]
    used = np.unique(F)
    remap = np.full(len(V), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return TriMesh(V[used], remap[F])


def write_obj(mesh: TriMesh, path: Path) -> None:
    """Write ``mesh`` as a Wavefront OBJ, atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["# wbc visual mesh (converted and simplified from the robot's source mesh)\n"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.faces]
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".obj")
    try:
        with os.fdopen(fd, "w") as f:
            f.writelines(lines)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


#: grid sizes tried by :func:`cached_obj`, finest first (m)
CELLS = (0.002, 0.003, 0.004, 0.006, 0.008, 0.012, 0.016, 0.024, 0.032, 0.048)


def simplify_to(mesh: TriMesh, max_faces: int) -> tuple[TriMesh, float]:
    """The finest clustering in :data:`CELLS` with at most ``max_faces`` triangles
    (the coarsest if none is small enough); returns the mesh and its cell (m)."""
    if len(mesh.faces) <= max_faces:
        return mesh, 0.0
    out, cell = mesh, 0.0
    for cell in CELLS:
        out = simplify(mesh, cell)
        if len(out.faces) <= max_faces:
            break
    return out, cell


def cached_obj(source: str | Path, scale: tuple[float, float, float] = (1.0, 1.0, 1.0),
               max_faces: int = 1200, cache: Path | None = None) -> Path:
    """Path of the cached OBJ for ``source``, simplified to at most ``max_faces``
    triangles (converted on first use, then read from the cache)."""
    source = Path(source)
    h = hashlib.sha256()
    h.update(source.read_bytes())
    h.update(repr((tuple(float(s) for s in scale), int(max_faces), CELLS,
                   CONVERTER_VERSION)).encode())
    out = (cache or cache_dir()) / "meshes" / f"{source.stem.lower()}-{h.hexdigest()[:16]}.obj"
    if not out.is_file():
        write_obj(simplify_to(load_mesh(source, scale), max_faces)[0], out)
    return out
