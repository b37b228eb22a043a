"""Dataset specs, generated datasets and writing them."""

from __future__ import annotations

import pytest

from evrp_eps.data import example_path
from evrp_eps.problem.datasets import (apply_overrides, generate_dataset, load_dataset,
                                       load_instance, output_kind, parse_generated,
                                       write_dataset)
from evrp_eps.problem.generators import generate
from evrp_eps.problem.io import load_json


def test_parse_generated():
    assert parse_generated("syn-ev12:100:7") == ("syn-ev12", 100, 7)
    assert parse_generated("SYN-EV6:3") == ("syn-ev6", 3, 0)
    assert parse_generated("data/x.json") is None
    for bad, frag in [("syn-ev6:0", "N = '0'"), ("syn-ev6:x", "N = 'x'"),
                      ("syn-ev6:3:-1", "SEED = '-1'"), ("nope:3", "unknown preset 'nope'"),
                      ("syn-ev6:1:2:3", "PRESET:N[:SEED]"),
                      # regression: seeds that 'generate --seed' refuses were taken
                      ("syn-ev6:2:4294967296", r"SEED = 4294967296 must lie in \[0, "
                                               r"4294967295\]")]:
        escaped = frag if "\\[" in frag else frag.replace("[", r"\[").replace("]", r"\]")
        with pytest.raises(ValueError, match=escaped):
            parse_generated(bad)
    assert parse_generated("syn-ev6:1:4294967295") == ("syn-ev6", 1, 4294967295)


def test_generate_dataset_matches_generate():
    a = generate_dataset("syn-ev6", 2, seed=5, horizon_h=24, chargers=2)
    b = generate("syn-ev6", 2, seed=5, horizon_h=24, chargers=2)
    assert [d.name for d in a] == [d.name for d in b]
    assert all(d.horizon_h == 24 and d.cs_chargers.min() == 2 for d in a)
    with pytest.raises(ValueError, match="n = 0"):
        generate_dataset("syn-ev6", 0)


@pytest.mark.parametrize("out, kind", [("a.json", "json"), ("a.npz", "npz"), ("d", "dir")])
def test_write_and_load_round_trip(tmp_path, assert_same, out, kind):
    n = 1 if kind == "json" else 3
    data = generate("syn-ev6", n, seed=1)
    assert output_kind(tmp_path / out, n) == kind
    paths = write_dataset(data, tmp_path / out, "syn-ev6")
    if kind == "dir":
        assert [p.name for p in paths] == ["syn-ev6-0000.json", "syn-ev6-0001.json",
                                           "syn-ev6-0002.json"]
    back = load_dataset(tmp_path / out)
    assert len(back) == n
    for x, y in zip(data, back):
        assert_same(x, y)


def test_output_kind_rejects(tmp_path):
    with pytest.raises(ValueError, match="one .json file but there are 2"):
        output_kind(tmp_path / "a.json", 2)
    (tmp_path / "f").write_text("x")
    with pytest.raises(ValueError, match="is a file"):
        output_kind(tmp_path / "f", 2)
    # regression: 'one.json/' (a folder) overwrote the file one.json
    (tmp_path / "one.json").write_text("x")
    with pytest.raises(ValueError, match="the '/' after it names a folder"):
        output_kind(f"{tmp_path / 'one.json'}/", 1)
    assert output_kind(f"{tmp_path / 'runs.json'}/", 2) == "dir"


def test_load_dataset_specs(tmp_path, assert_same):
    assert_same(load_dataset("example")[0], load_json(example_path()))
    assert [d.name for d in load_dataset("syn-ev6:2:3")] == ["syn-ev6/seed3/0", "syn-ev6/seed3/1"]
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        load_dataset(tmp_path / "missing.npz")
    with pytest.raises(FileNotFoundError, match="syn-ev6:N"):
        load_dataset("syn-ev6")
    with pytest.raises(FileNotFoundError, match="no .json instance"):
        load_dataset(tmp_path)
    with pytest.raises(ValueError, match="this is a .npz batch of instances, which 'evrp-eps "
                                         "evaluate' runs"):
        load_instance(tmp_path / "x.npz")
    with pytest.raises(ValueError, match="this is a folder of instances"):
        load_instance(tmp_path)
    with pytest.raises(FileNotFoundError):
        load_instance(tmp_path / "x.json")


def test_apply_overrides():
    d = generate("syn-ev6", 1)[0]
    (e,) = apply_overrides([d], horizon_h=36, chargers=4)
    assert e.horizon_h == 36 and e.cs_chargers.tolist() == [4] * d.n_cs
    assert apply_overrides([d])[0] is d


