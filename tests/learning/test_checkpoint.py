"""Policy checkpoints: round trip, and clear errors for files that do not fit."""

from __future__ import annotations

import pytest
import torch
from policy_helpers import SMALL

from evrp_eps.learning.checkpoint import CheckpointError, load_policy, save_policy
from evrp_eps.learning.policy import NodeSelector, PolicyConfig


def test_round_trip_keeps_config_and_weights(tmp_path, policy):
    path = tmp_path / "p.pt"
    save_policy(policy, path, note="x")
    loaded = load_policy(path)
    assert loaded.config == policy.config
    for (name, a), (_, b) in zip(policy.state_dict().items(), loaded.state_dict().items()):
        assert torch.equal(a, b), name


def test_wrong_shape_checkpoint_names_the_tensor_and_both_shapes(tmp_path, policy):
    path = tmp_path / "p.pt"
    save_policy(policy, path)
    bigger = PolicyConfig(**{**SMALL.to_dict(), "embed_dim": 32})
    with pytest.raises(CheckpointError) as err:
        load_policy(path, config=bigger)
    msg = str(err.value)
    assert "embed_bs.weight" in msg and "(16, 4)" in msg and "(32, 4)" in msg
    assert str(path) in msg


def test_missing_and_unexpected_tensors_are_named(tmp_path, policy):
    path = tmp_path / "p.pt"
    save_policy(policy, path)
    deeper = PolicyConfig(**{**SMALL.to_dict(), "node_layers": 2})
    with pytest.raises(CheckpointError, match="missing tensor 'node_tower.layers.1"):
        load_policy(path, config=deeper)
    shallower = PolicyConfig(**{**SMALL.to_dict(), "ev_layers": 0})
    with pytest.raises(CheckpointError, match="unexpected tensor 'ev_tower.layers.0"):
        load_policy(path, config=shallower)


def test_not_a_checkpoint(tmp_path):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not torch")
    with pytest.raises(CheckpointError, match="not an evrp-eps policy checkpoint") as info:
        load_policy(junk)
    # (torch's own message advised weights_only=False, which can run code from the file)
    assert "weights_only" not in str(info.value) and "http" not in str(info.value)
    other = tmp_path / "other.pt"
    torch.save({"weights": 1}, other)
    with pytest.raises(CheckpointError, match="not an evrp-eps policy"):
        load_policy(other)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_policy(tmp_path / "nope.pt")


def test_save_is_atomic_on_failure(tmp_path, policy, monkeypatch):
    path = tmp_path / "p.pt"
    save_policy(policy, path)
    before = path.read_bytes()

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(torch, "save", boom)
    with pytest.raises(RuntimeError):
        save_policy(NodeSelector(SMALL), path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["p.pt"]  # no temporary left behind


def test_a_damaged_file_is_refused_by_its_digest(tmp_path, policy):
    # regression: bytes flipped inside a policy file loaded without complaint and
    # gave plans 10-35 % worse
    path = tmp_path / "p.pt"
    save_policy(policy, path)
    payload = torch.load(path, weights_only=True)
    assert len(payload["digest"]) == 64
    name = next(iter(payload["state_dict"]))
    payload["state_dict"][name].view(-1)[0] += 1.0  # one weight changed, digest kept
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="damaged"):
        load_policy(path)


def test_flipped_bytes_never_load_silently(tmp_path, policy):
    path = tmp_path / "p.pt"
    save_policy(policy, path)
    raw = bytearray(path.read_bytes())
    refused = 0
    for at in range(len(raw) // 3, len(raw), max(1, len(raw) // 40)):
        damaged = bytearray(raw)
        damaged[at: at + 8] = bytes(b ^ 0xFF for b in damaged[at: at + 8])
        bad = tmp_path / "bad.pt"
        bad.write_bytes(bytes(damaged))
        try:
            loaded = load_policy(bad)
        except CheckpointError:
            refused += 1
            continue
        # a flip that loads must have changed nothing that matters (e.g. padding)
        for (n, a), (_, b) in zip(policy.state_dict().items(), loaded.state_dict().items()):
            assert torch.equal(a, b), n
    assert refused > 0


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_weights_are_refused(tmp_path, policy, value):
    with torch.no_grad():
        next(policy.parameters()).view(-1)[3] = value
    path = tmp_path / "p.pt"
    save_policy(policy, path)  # a valid digest: the weights themselves are the problem
    with pytest.raises(CheckpointError, match="NaN or infinite"):
        load_policy(path)


def test_regression_a_custom_baselines_numpy_state_is_written_readably(tmp_path):
    # a baseline whose state or epoch statistics held numpy values made a last.pt
    # that every reader refused (and the run could not resume)
    import numpy as np

    from evrp_eps.learning.checkpoint import atomic_save, plain

    state = plain({"hist": np.zeros(3), "p": np.float64(0.5), "ok": np.bool_(True),
                   "rows": [np.int64(2), (1.5, "a")]}, "baseline.state_dict()")
    assert state["p"] == 0.5 and type(state["p"]) is float and state["ok"] is True
    assert isinstance(state["hist"], torch.Tensor) and state["rows"] == [2, (1.5, "a")]
    atomic_save({"format": "x", "baseline": state}, tmp_path / "c.pt")
    assert torch.load(tmp_path / "c.pt", weights_only=True)["baseline"]["p"] == 0.5
    with pytest.raises(TypeError, match=r"baseline.state_dict\(\)\['f'\] is a builtin_function_or_method: a "
                                        "checkpoint holds only numbers"):
        plain({"f": len}, "baseline.state_dict()")


def test_only_a_node_selector_can_be_written_and_cuda_is_named_without_one(tmp_path, policy):
    with pytest.raises(TypeError, match="the policy is a Linear, not a NodeSelector"):
        save_policy(torch.nn.Linear(2, 2), tmp_path / "p.pt")
    save_policy(policy, tmp_path / "p.pt")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="device = 'cuda': no CUDA device is available"):
            load_policy(tmp_path / "p.pt", device="cuda")


def test_regression_bundled_policies_load_by_name_as_a_copy_of_their_own():
    # load_policy("fast") said the checkpoint 'fast' does not exist, and the only
    # documented way to get the module was the solver's own shared copy
    from evrp_eps.data import policy_path
    from evrp_eps.learning.solver import load_solver_policy

    mine = load_policy("fast")
    same = load_policy(policy_path("fast"))
    for a, b in zip(mine.state_dict().values(), same.state_dict().values()):
        assert torch.equal(a, b)
    assert mine is not load_solver_policy("fast")
    with torch.no_grad():  # (training it leaves the solver's copy alone)
        next(mine.parameters()).add_(1.0)
    assert not torch.equal(next(mine.parameters()), next(load_solver_policy("fast").parameters()))
