"""Distance matrices (km) from planar or lat/lon coordinates."""

from __future__ import annotations

import numpy as np

EARTH_RADIUS_KM = 6371.0088
"""Mean Earth radius (IUGG), km."""


BLOCK_ELEMENTS = 1 << 21
"""Entries computed at once: the matrices are filled in blocks of rows, so that
the temporaries stay a few tens of MB however many nodes (the (n, n) result is
the only full-size array)."""


def _rows(n: int):
    step = max(1, BLOCK_ELEMENTS // max(n, 1))
    for a in range(0, n, step):
        yield slice(a, min(n, a + step))


def euclidean_km(points: np.ndarray) -> np.ndarray:
    """(n, n) Euclidean distances for planar (x, y) points in km."""
    n = len(points)
    out = np.empty((n, n))
    for rows in _rows(n):  # the same arithmetic as on the whole matrix, block by block
        diff = points[rows, None, :] - points[None, :, :]
        out[rows] = np.sqrt((diff**2).sum(axis=-1))
    return out


def haversine_km(latlon_deg: np.ndarray) -> np.ndarray:
    """(n, n) great-circle distances in km for (lat, lon) points in degrees."""
    lat = np.radians(latlon_deg[:, 0])
    lon = np.radians(latlon_deg[:, 1])
    cos_lat = np.cos(lat)
    n = len(lat)
    out = np.empty((n, n))
    for rows in _rows(n):
        dlat = lat[rows, None] - lat[None, :]
        dlon = lon[rows, None] - lon[None, :]
        a = np.sin(dlat / 2) ** 2 + cos_lat[rows, None] * cos_lat[None, :] * np.sin(dlon / 2) ** 2
        out[rows] = 2 * EARTH_RADIUS_KM * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))
    return out


def haversine_pairs_km(a_deg: np.ndarray, b_deg: np.ndarray) -> np.ndarray:
    """(n,) great-circle km from each (lat, lon) point of ``a_deg`` to the same row of
    ``b_deg`` (degrees; either may be a single point)."""
    a, b = np.radians(np.atleast_2d(a_deg)), np.radians(np.atleast_2d(b_deg))
    h = (np.sin((a[:, 0] - b[:, 0]) / 2) ** 2
         + np.cos(a[:, 0]) * np.cos(b[:, 0]) * np.sin((a[:, 1] - b[:, 1]) / 2) ** 2)
    return 2 * EARTH_RADIUS_KM * np.arcsin(np.sqrt(np.clip(h, 0.0, 1.0)))


def distance_matrix_km(points: np.ndarray, coordinates: str) -> np.ndarray:
    """Distance matrix for ``coordinates`` in {'planar', 'latlon'}."""
    if coordinates == "planar":
        return euclidean_km(points)
    if coordinates == "latlon":
        return haversine_km(points)
    raise ValueError(f"coordinates = {coordinates!r}: no distance formula (give distance_km)")
