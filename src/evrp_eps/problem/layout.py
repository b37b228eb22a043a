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
        d2 = np.asarray(data.distance_km, dtype=np.float64) ** 2
        d2 = 0.5 * (d2 + d2.T)
        n = d2.shape[0]
        j = np.eye(n) - 1.0 / n
        w, v = np.linalg.eigh(-0.5 * j @ d2 @ j)
        top = np.argsort(w)[::-1][:2]
        xy = v[:, top] * np.sqrt(np.clip(w[top], 0.0, None))
    lo = xy.min(axis=0)
    span = float((xy.max(axis=0) - lo).max())
    return (xy - lo) / (span if span > 0 else 1.0)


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
