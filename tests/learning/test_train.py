"""Training: the loss falls, resume is exact, DDP keeps ranks identical."""

from __future__ import annotations

import os
import socket

import pytest
import torch
from policy_helpers import SMALL, small_instances

from evrp_eps.learning.checkpoint import CheckpointError, load_policy
from evrp_eps.learning.policy import NodeSelector
from evrp_eps.learning.train import TrainConfig, Trainer, _seed, train

OVERRIDES = tuple(SMALL.to_dict().items())


def tiny_config(**kw) -> TrainConfig:
    base = dict(presets=("syn-bs-8",), horizons_h=(6.0,), epochs=3, batches_per_epoch=2,
                batch_size=4, imitation_epochs=1, baseline="rollout", samples_per_instance=2,
                valid_size=4, seed=5, policy_overrides=OVERRIDES)
    return TrainConfig(**{**base, **kw})


def state(path):
    return load_policy(path).state_dict()


def test_imitation_lowers_the_loss_on_a_fixed_batch(tmp_path):
    fixed = small_instances(4, seed=11)
    cfg = tiny_config(epochs=8, imitation_epochs=8, batches_per_epoch=1, batch_size=4,
                      imitation_lr=3e-3)
    result = train(cfg, tmp_path, device="cpu", progress=False, train_instances=fixed)
    losses = [row["loss"] for row in result.log]
    assert losses[-1] < 0.8 * losses[0], losses


def test_reinforce_lowers_the_cost_weighted_loss_on_a_fixed_batch(tmp_path):
    """With a fixed batch and sampling seed, REINFORCE steps reduce the
    surrogate loss the first step computed (checked by recomputing it)."""
    fixed = small_instances(4, seed=12)
    cfg = tiny_config(epochs=1, imitation_epochs=0, batches_per_epoch=1, lr=1e-2,
                      baseline="shared", samples_per_instance=4)
    trainer = Trainer(cfg, tmp_path, device="cpu", progress=False, train_instances=fixed)
    trainer._ensure_baseline()
    trainer._set_lr(1)
    first = trainer.train_batch(1, 0)["loss"]
    for _ in range(5):
        last = trainer.train_batch(1, 0)["loss"]
    assert last < first


def test_resume_gives_the_same_parameters_as_an_uninterrupted_run(tmp_path):
    cfg = tiny_config(epochs=3, imitation_epochs=1)
    full = train(cfg, tmp_path / "full", device="cpu", progress=False)
    # the same run, stopped after 2 epochs and resumed to 3
    train(tiny_config(epochs=2, imitation_epochs=1), tmp_path / "cut", device="cpu",
          progress=False)
    resumed = train(cfg, tmp_path / "cut", device="cpu", progress=False, resume=True)
    a, b = torch.load(tmp_path / "full" / "last.pt"), torch.load(tmp_path / "cut" / "last.pt")
    for name, t in a["state_dict"].items():
        assert torch.equal(t, b["state_dict"][name]), name
    for name, t in a["baseline"]["policy"].items():
        assert torch.equal(t, b["baseline"]["policy"][name]), name
    assert [r["valid_obj"] for r in full.log] == [r["valid_obj"] for r in resumed.log]
    lines = (tmp_path / "cut" / "log.csv").read_text().splitlines()
    assert len(lines) == 4 and lines[0].startswith("epoch,phase,loss")


def test_every_epoch_leaves_a_checkpoint_and_the_best_policy(tmp_path):
    result = train(tiny_config(epochs=2), tmp_path, device="cpu", progress=False)
    ckpt = torch.load(tmp_path / "last.pt")
    assert ckpt["epoch"] == 2 and len(ckpt["log"]) == 2
    best = load_policy(result.best_path)
    assert best.config == SMALL
    assert result.best_valid_obj == min(r["valid_obj"] for r in result.log)


def test_resume_refuses_a_different_config(tmp_path):
    train(tiny_config(epochs=1), tmp_path, device="cpu", progress=False)
    with pytest.raises(CheckpointError, match="lr"):
        train(tiny_config(epochs=2, lr=0.5), tmp_path, device="cpu", progress=False, resume=True)


@pytest.mark.parametrize("bad, field", [
    ({"epochs": 0}, "epochs"), ({"imitation_epochs": 9}, "imitation_epochs"),
    ({"baseline": "critic"}, "baseline"), ({"policy": "huge"}, "policy"),
    ({"baseline": "shared", "samples_per_instance": 1}, "samples_per_instance"),
])
def test_bad_train_config_names_the_field(bad, field):
    with pytest.raises(ValueError, match=field):
        tiny_config(**bad)


def test_cuda_request_without_cuda_fails_clearly(tmp_path):
    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    with pytest.raises(ValueError, match="no CUDA device"):
        Trainer(tiny_config(), tmp_path, device="cuda")


# ------------------------------------------------------------------ DDP
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank: int, world: int, port: int, out: str) -> None:
    os.environ.update(WORLD_SIZE=str(world), RANK=str(rank), LOCAL_RANK=str(rank),
                      MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    torch.set_num_threads(1)
    trainer = Trainer(tiny_config(epochs=2, imitation_epochs=1, batch_size=4),
                      os.path.join(out, "run"), device="cpu", progress=False)
    trainer.fit()
    torch.save(trainer.policy.state_dict(), os.path.join(out, f"rank{rank}.pt"))
    torch.distributed.destroy_process_group()


def test_ddp_two_cpu_ranks_keep_identical_parameters(tmp_path):
    torch.multiprocessing.spawn(_ddp_worker, args=(2, _free_port(), str(tmp_path)), nprocs=2)
    r0, r1 = (torch.load(tmp_path / f"rank{r}.pt") for r in (0, 1))
    start = load_policy(tmp_path / "run" / "last.pt").state_dict()
    torch.manual_seed(_seed(5, 0xC0FFEE))  # the trainer's initialisation
    fresh = NodeSelector(SMALL).state_dict()
    for name in r0:
        assert torch.equal(r0[name], r1[name]), name
        assert torch.equal(r0[name], start[name]), name  # rank 0 wrote last.pt
    assert any(not torch.equal(r0[n], fresh[n]) for n in r0), "training changed nothing"
