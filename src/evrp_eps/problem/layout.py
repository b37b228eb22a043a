"""A planar layout of an instance's nodes, for every coordinate kind.

Used by the learned policy's features, CP-TSN's clustering of base stations
and the plots.
"""

from __future__ import annotations

import numpy as np

from evrp_eps.problem.data import ProblemData

__all__ = ["node_positions", "pack_positions"]


def node_positions(data: ProblemData) -> np.ndarray:
    """(n_nodes, 2) node positions scaled into the unit square.

    Planar coordinates are used as they are; lat/lon ones are projected onto the
    plane around their mean (east along x, north along y, longitudes taken the short
    way round, so that a network across the 180th meridian stays in one piece); for
    a bare distance matrix a classical multidimensional scaling of the distances
    gives a planar layout, so every instance kind has positions.
    """
    if data.coordinates == "planar":
        xy = np.vstack([data.bs_pos, data.cs_pos]).astype(np.float64)
    elif data.coordinates == "latlon":
        # (a scaling of the haversine matrix gives about the same map, turned
        # arbitrarily, at a cost cubic in the nodes: 9 s for 2,200 of them)
        xy = _projected(np.vstack([data.bs_pos, data.cs_pos]).astype(np.float64))
    else:
        xy = _scaled(np.asarray(data.distance_km, dtype=np.float64))
    lo = xy.min(axis=0)
    span = float((xy.max(axis=0) - lo).max())
    return (xy - lo) / (span if span > 0 else 1.0)


DENSE_SCALING_NODES = 300
"""Up to this many nodes the scaling of a distance matrix decomposes it whole; above,
only its two leading eigenvectors are sought (Lanczos), in time quadratic in the
nodes instead of cubic: 2,200 nodes took 9 s the whole way."""


def _scaled(dist_km: np.ndarray) -> np.ndarray:
    """(n, 2) classical multidimensional scaling of a distance matrix (made
    symmetric): the two leading eigenvectors of the doubly centred squared distances,
    each scaled by the root of its eigenvalue."""
    d2 = dist_km ** 2
    d2 = 0.5 * (d2 + d2.T)
    n = d2.shape[0]
    if n <= DENSE_SCALING_NODES:
        j = np.eye(n) - 1.0 / n
        w, v = np.linalg.eigh(-0.5 * j @ d2 @ j)
        top = np.argsort(w)[::-1][:2]
        return v[:, top] * np.sqrt(np.clip(w[top], 0.0, None))
    from scipy.sparse.linalg import LinearOperator, eigsh

    def centred(x: np.ndarray) -> np.ndarray:  # -0.5 J d2 J x, J = I - 1/n
        x = x - x.mean(axis=0)
        y = d2 @ x
        return -0.5 * (y - y.mean(axis=0))

    op = LinearOperator((n, n), matvec=centred, matmat=centred, dtype=np.float64)
    start = np.cos(np.arange(n) * 0.7 + 0.3)  # (a fixed start: the same layout each time)
    w, v = eigsh(op, k=2, which="LA", v0=start)
    order = np.argsort(w)[::-1]
    return v[:, order] * np.sqrt(np.clip(w[order], 0.0, None))


def _projected(latlon_deg: np.ndarray) -> np.ndarray:
    """(n, 2) equirectangular map of (lat, lon) degrees around their mean, in degrees
    of latitude: longitudes relative to their circular mean, in [-180, 180)."""
    lat, lon = latlon_deg[:, 0], np.radians(latlon_deg[:, 1])
    lon0 = np.arctan2(np.sin(lon).mean(), np.cos(lon).mean())
    east = np.degrees((lon - lon0 + np.pi) % (2 * np.pi) - np.pi)
    lat0 = np.radians(0.5 * (lat.min() + lat.max()))
    return np.column_stack([east * np.cos(lat0), lat])


def pack_positions(instances) -> np.ndarray:
    """(I, n_nodes, 2) unit positions of same-sized instances."""
    return np.ascontiguousarray(np.stack([node_positions(d) for d in instances]))
