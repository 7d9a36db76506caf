"""Stage 5: segmentation of the remaining points into obstacle clusters, with outlier rejection.

NOTES.md section 4: "a Kinect point cloud is segmented into clusters (the
paper: continuous K-means, 'supervoxels')".  We cluster the occupied voxels by
**connectivity** instead: two voxels belong to the same obstacle when they
touch (``connectivity`` 6, 18 or 26 neighbours; ``gap`` > 1 also links voxels
up to ``gap`` edges apart).  That is single-linkage clustering at the voxel
scale, which is DBSCAN with ``eps`` = the neighbour distance and
``min_samples = 1``; two implementations give identical clusters:

- ``components`` (default): ``scipy.ndimage.label`` on a dense occupancy grid
  over the voxels' bounding box: C code, O(voxels + cells), no neighbour search;
- ``dbscan``: ``sklearn.cluster.DBSCAN`` on the voxel centres (lattice units,
  so ``eps`` is exact), for those who want the textbook algorithm (1.4 ms
  against 0.24 ms for ``components`` on the bench scene at 320x240).

Why not k-means ("supervoxels"): k-means needs the number of clusters
beforehand (the number of obstacles is what we want to find), splits one
object into several or merges two with a fixed k, assigns every point to some
cluster (noise included: no outlier rejection), and iterates from random
starts (run-to-run differences, more time per frame).  Connectivity needs one
physical parameter (the voxel size), is deterministic, and a cluster is an
object up to the voxel resolution.

**Outlier rejection.**  A cluster with fewer than ``min_voxels`` voxels or
fewer than ``min_points`` pixels is noise (speckles, flying pixels at depth
edges, a few mis-read pixels): the sensor sees a real obstacle as a patch of
pixels, and noise does not line up into a connected patch.  Together with the
voxel stage's ``min_points`` per voxel this is the guard against phantom
obstacles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from wbc.perception.voxel import Voxels

#: labels of rejected (outlier) voxels
NOISE = -1


@dataclass(frozen=True)
class Cluster:
    """One obstacle cluster: ``id`` (0-based), its voxel centroids ``points``
    (n, 3) (m, world), ``support`` (pixels behind it), ``centroid`` (m) and the
    world box ``lo``/``hi`` (m) of its points; ``counts`` (n,): pixels behind
    each voxel (None: one each)."""

    id: int
    points: np.ndarray
    support: int
    centroid: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    counts: np.ndarray | None = None

    @property
    def extent(self) -> np.ndarray:
        """Size of the cluster's world box (m)."""
        return self.hi - self.lo


def _structure(connectivity: int, gap: int) -> np.ndarray:
    """Neighbourhood of ``connectivity`` grown to reach ``gap`` voxel edges."""
    base = ndimage.generate_binary_structure(3, {6: 1, 18: 2, 26: 3}[connectivity])
    if gap == 1:
        return base
    return ndimage.iterate_structure(base, gap)


def _first_order(ijk: np.ndarray, raw: np.ndarray) -> np.ndarray:
    """Renumber labels ``raw`` by the lexicographic order of each cluster's first voxel
    (the raster order ``ndimage.label`` numbers them in)."""
    order = np.lexsort((ijk[:, 2], ijk[:, 1], ijk[:, 0]))
    first: dict[int, int] = {}
    for i in order:
        first.setdefault(int(raw[i]), len(first))
    lut = np.empty(max(first) + 1, dtype=int)
    for k, v in first.items():
        lut[k] = v
    return lut[raw]


def label_components(ijk: np.ndarray, connectivity: int = 26, gap: int = 1) -> np.ndarray:
    """Connected-component label (0..K-1) of each voxel (lattice coords (M, 3)),
    numbered in raster order of the clusters' first voxels."""
    if len(ijk) == 0:
        return np.zeros(0, dtype=int)
    lo = ijk.min(axis=0)
    rel = ijk - lo
    dims = tuple(int(x) for x in rel.max(axis=0) + 1)
    if gap == 1:
        grid = np.zeros(dims, dtype=bool)
        grid[rel[:, 0], rel[:, 1], rel[:, 2]] = True
        lab, _ = ndimage.label(grid, structure=_structure(connectivity, 1))
        return lab[rel[:, 0], rel[:, 1], rel[:, 2]].astype(int) - 1
    # grown neighbourhood: a graph whose edges join voxels one structure offset apart
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    index = np.full(dims, -1, dtype=np.int64)
    index[rel[:, 0], rel[:, 1], rel[:, 2]] = np.arange(len(rel))
    offs = np.argwhere(_structure(connectivity, gap)) - gap
    rows, cols = [], []
    for o in offs:
        if not np.any(o > 0) and not (np.all(o == 0)):
            continue                                   # each pair once (o and -o)
        nb = rel + o
        ok = np.all((nb >= 0) & (nb < dims), axis=1)
        j = np.full(len(rel), -1, dtype=np.int64)
        j[ok] = index[nb[ok, 0], nb[ok, 1], nb[ok, 2]]
        m = j >= 0
        rows.append(np.flatnonzero(m))
        cols.append(j[m])
    r, c = np.concatenate(rows), np.concatenate(cols)
    n = len(rel)
    _, raw = connected_components(coo_matrix((np.ones(len(r)), (r, c)), shape=(n, n)),
                                  directed=False)
    return _first_order(ijk, raw)


def label_dbscan(ijk: np.ndarray, connectivity: int = 26, gap: int = 1) -> np.ndarray:
    """The same labels as :func:`label_components`, by scikit-learn's DBSCAN
    (``min_samples = 1``) on the lattice coordinates; clusters numbered in the
    order :func:`label_components` gives them (lexicographic first voxel)."""
    from sklearn.cluster import DBSCAN

    if len(ijk) == 0:
        return np.zeros(0, dtype=int)
    metric, eps = dbscan_metric(connectivity, gap)
    raw = DBSCAN(eps=eps, min_samples=1, metric=metric).fit(ijk.astype(float)).labels_
    return _first_order(ijk, raw)


def dbscan_metric(connectivity: int, gap: int) -> tuple[str, float]:
    """DBSCAN metric and ``eps`` (lattice units) whose neighbourhood is the voxel
    structure of ``connectivity`` grown ``gap`` times: the Manhattan ball (6), the
    Euclidean ball of radius sqrt(2) (18, gap 1 only) or the Chebyshev ball (26)."""
    if connectivity == 26:
        return "chebyshev", gap + 0.5
    if connectivity == 6:
        return "manhattan", gap + 0.5
    if gap == 1:
        return "euclidean", 1.5
    raise ValueError("dbscan with connectivity 18 supports gap 1 only (no single metric "
                     "gives the grown 18-neighbourhood); use connectivity 6 or 26")


class Segmenter:
    """Clusters voxels into obstacles and rejects outliers (module docstring)."""

    def __init__(self, method: str = "components", connectivity: int = 26,
                 min_voxels: int = 3, min_points: int = 8, gap: int = 1) -> None:
        if method not in ("components", "dbscan"):
            raise ValueError(f"method must be 'components' or 'dbscan', got {method!r}")
        self.method = method
        self.connectivity = connectivity
        self.min_voxels = int(min_voxels)
        self.min_points = int(min_points)
        self.gap = int(gap)

    def labels(self, voxels: Voxels) -> np.ndarray:
        """Cluster label (0..K-1) of each voxel, :data:`NOISE` for rejected ones;
        clusters numbered by decreasing support."""
        f = label_components if self.method == "components" else label_dbscan
        raw = f(voxels.ijk, self.connectivity, self.gap)
        if len(raw) == 0:
            return raw
        n = raw.max() + 1
        nvox = np.bincount(raw, minlength=n)
        sup = np.bincount(raw, weights=voxels.counts, minlength=n)
        ok = (nvox >= self.min_voxels) & (sup >= self.min_points)
        keep = np.flatnonzero(ok)
        keep = keep[np.argsort(-sup[keep], kind="stable")]
        remap = np.full(n, NOISE, dtype=int)
        remap[keep] = np.arange(len(keep))
        return remap[raw]

    def clusters(self, voxels: Voxels, labels: np.ndarray) -> list[Cluster]:
        """The :class:`Cluster` of each label >= 0."""
        out = []
        if len(labels) == 0:
            return out
        order = np.argsort(labels, kind="stable")
        ls = labels[order]
        starts = np.searchsorted(ls, np.arange(ls.max() + 1 if len(ls) else 0))
        ends = np.r_[starts[1:], len(ls)]
        for k, (s, e) in enumerate(zip(starts, ends, strict=True)):
            idx = order[s:e]
            if len(idx) == 0:
                continue
            P = voxels.points[idx]
            w = voxels.counts[idx]
            out.append(Cluster(k, P, int(w.sum()), (P * w[:, None]).sum(0) / w.sum(),
                               P.min(axis=0), P.max(axis=0), w))
        return out
