"""Planar layouts of lat/lon instances: distances kept, the 180th meridian crossed."""

from __future__ import annotations

import numpy as np

from evrp_eps.problem import Builder, Params
from evrp_eps.problem.layout import node_positions


def latlon_network(lon0: float, lat0: float = -17.8):
    """Four BSs and two CSs within about 40 km of (lat0, lon0); longitudes past 180
    degrees wrap round to -180."""
    def lon(dlon):
        return (lon0 + dlon + 180.0) % 360.0 - 180.0

    b = Builder(Params(), coordinates="latlon")
    for dlat, dlon in ((0.0, -0.2), (0.2, 0.0)):
        b.add_charge_station(lat0 + dlat, lon(dlon), rate_kw=50)
    for dlat, dlon in ((0.1, 0.1), (-0.1, 0.15), (0.05, -0.18), (-0.15, -0.05)):
        b.add_base_station(lat0 + dlat, lon(dlon), capacity_kwh=11.7, consumption_kw=1.5,
                           initial_kwh=5.0)
    b.add_ev(0)
    return b.build()


def test_latlon_positions_keep_the_distances():
    data = latlon_network(178.0)
    xy = node_positions(data)
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    off = ~np.eye(data.n_nodes, dtype=bool)
    ratio = d[off] / data.distance_km[off]
    np.testing.assert_allclose(ratio, np.median(ratio), rtol=0.01)
    assert xy.min() == 0.0 and xy.max() == 1.0


def test_regression_a_network_across_the_180th_meridian_stays_in_one_piece():
    # sites on both sides of +-180 degrees get the map the same network has anywhere
    across = latlon_network(179.95)
    lons = np.concatenate([across.bs_pos[:, 1], across.cs_pos[:, 1]])
    assert (lons < -179).any() and (lons > 179).any()
    np.testing.assert_allclose(node_positions(across), node_positions(latlon_network(10.0)),
                               atol=1e-9)


def test_regression_latlon_positions_are_a_map_north_up_without_a_scaling_of_the_matrix(
        monkeypatch):
    # a scaling of the distance matrix turned the map arbitrarily and cost time cubic in
    # the nodes (9 s for 2,200, counted against a search's time limit)
    def no_scaling(*_args, **_kwargs):
        raise AssertionError("lat/lon positions need no eigen-decomposition")

    monkeypatch.setattr(np.linalg, "eigh", no_scaling)
    data = latlon_network(179.95)
    xy = node_positions(data)
    lat = np.concatenate([data.bs_pos[:, 0], data.cs_pos[:, 0]])
    east = (np.concatenate([data.bs_pos[:, 1], data.cs_pos[:, 1]]) - 179.95 + 180) % 360 - 180
    assert np.argsort(xy[:, 1]).tolist() == np.argsort(lat).tolist()
    assert np.argsort(xy[:, 0]).tolist() == np.argsort(east).tolist()


def test_regression_a_large_matrix_is_scaled_without_decomposing_it_whole(monkeypatch):
    # the whole eigen-decomposition (and two n x n matrix products) took 11 s at 2,200
    # nodes; the two leading eigenvectors alone give a layout that keeps the distances
    from evrp_eps.problem import layout
    from evrp_eps.problem.generators import generate

    data = generate("syn-bs20-ev3", 1, seed=1)[0]
    matrix = data.replace(coordinates="matrix", distance_km=data.distance_km)
    monkeypatch.setattr(layout, "DENSE_SCALING_NODES", 10)

    def no_whole_decomposition(*_args, **_kwargs):
        raise AssertionError("a large matrix is not decomposed whole")

    monkeypatch.setattr(np.linalg, "eigh", no_whole_decomposition)
    xy = node_positions(matrix)
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    off = ~np.eye(matrix.n_nodes, dtype=bool)
    ratio = d[off] / matrix.distance_km[off]
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)  # planar distances: exact
    np.testing.assert_array_equal(node_positions(matrix), xy)  # the same layout each time
