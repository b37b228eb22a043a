"""Distance matrices (km) from planar or lat/lon coordinates."""

from __future__ import annotations

import numpy as np

EARTH_RADIUS_KM = 6371.0088
"""Mean Earth radius (IUGG), km."""


def euclidean_km(points: np.ndarray) -> np.ndarray:
    """(n, n) Euclidean distances for planar (x, y) points in km."""
    diff = points[:, None, :] - points[None, :, :]
    return np.sqrt((diff**2).sum(axis=-1))


def haversine_km(latlon_deg: np.ndarray) -> np.ndarray:
    """(n, n) great-circle distances in km for (lat, lon) points in degrees."""
    lat = np.radians(latlon_deg[:, 0])
    lon = np.radians(latlon_deg[:, 1])
    dlat = lat[:, None] - lat[None, :]
    dlon = lon[:, None] - lon[None, :]
    a = np.sin(dlat / 2) ** 2 + np.cos(lat)[:, None] * np.cos(lat)[None, :] * np.sin(dlon / 2) ** 2
    return 2 * EARTH_RADIUS_KM * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def distance_matrix_km(points: np.ndarray, coordinates: str) -> np.ndarray:
    """Distance matrix for ``coordinates`` in {'planar', 'latlon'}."""
    if coordinates == "planar":
        return euclidean_km(points)
    if coordinates == "latlon":
        return haversine_km(points)
    raise ValueError(f"coordinates = {coordinates!r}: no distance formula (give distance_km)")
