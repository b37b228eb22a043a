"""Training: the loss falls, resume is exact, DDP keeps ranks identical."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import re
import socket
import subprocess
import sys

import numpy as np
import pytest
import torch
from policy_helpers import SMALL, small_instances

from evrp_eps.learning.checkpoint import DIGEST_KEY, CheckpointError, load_policy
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


TIMING = {"seconds", "wall_s", "cpu_s", DIGEST_KEY}
"""What a resumed run may write differently: wall-clock figures, and the digest
of a checkpoint that holds them."""


def assert_same(a, b, where: str = "checkpoint") -> None:
    """``a`` and ``b`` (nested dicts, lists, tensors, numbers) are equal, bit for
    bit, except for the TIMING keys."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{where}: keys {set(a) ^ set(b)}"
        for k in a:
            if k not in TIMING:
                assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), where
        for n, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{n}]")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), where
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


RESUME_IN_A_FRESH_PROCESS = """
import json, sys
from evrp_eps.learning.train import TrainConfig, train
config = TrainConfig.from_dict(json.loads(sys.argv[1]))
train(config, sys.argv[2], device="cpu", progress=False, resume=True)
"""


def test_resume_in_a_fresh_process_continues_the_run_exactly(tmp_path):
    """Cut after epoch 1, where the rollout baseline was replaced, and resume in a
    new process to epoch 3 (which replaces it again): weights, optimiser state,
    baseline, best.pt and every log column but the timings are those of the
    uninterrupted run."""
    cfg = tiny_config(epochs=3, imitation_epochs=0, batches_per_epoch=3, valid_size=8, seed=4,
                      lr=3e-3)
    full = train(cfg, tmp_path / "full", device="cpu", progress=False)
    assert [r["baseline_replaced"] for r in full.log] == [True, False, True]
    train(dataclasses.replace(cfg, epochs=1), tmp_path / "cut", device="cpu", progress=False)
    done = subprocess.run([sys.executable, "-c", RESUME_IN_A_FRESH_PROCESS,
                           json.dumps(cfg.to_dict()), str(tmp_path / "cut")],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    for name in ("last.pt", "best.pt"):
        a, b = (torch.load(tmp_path / run / name) for run in ("full", "cut"))
        assert_same(a, b, name)
    assert torch.load(tmp_path / "cut" / "last.pt")["optimizer"]["state"]  # Adam's moments
    rows = [list(csv.DictReader((tmp_path / run / "log.csv").open())) for run in ("full", "cut")]
    assert len(rows[0]) == 3
    assert_same(rows[0], rows[1], "log.csv")


def test_every_epoch_leaves_a_checkpoint_and_the_best_policy(tmp_path):
    result = train(tiny_config(epochs=2), tmp_path, device="cpu", progress=False)
    ckpt = torch.load(tmp_path / "last.pt")
    assert ckpt["epoch"] == 2 and len(ckpt["log"]) == 2
    best = load_policy(result.best_path)
    assert best.config == SMALL
    assert result.best_valid_obj == min(r["valid_obj"] for r in result.log)


def test_regression_a_custom_baseline_with_numpy_values_leaves_a_readable_checkpoint(tmp_path):
    # its numpy statistics and state made a last.pt that every reader refused
    import numpy as np

    from evrp_eps.learning.checkpoint import read_checkpoint

    class MeanBaseline:
        def costs(self, instances, obj):
            return np.full_like(obj, obj.mean())

        def epoch_end(self, policy, valid):
            return {"baseline_valid_obj": np.mean(valid), "p_value": np.float64("nan"),
                    "baseline_replaced": np.bool_(False)}

        def state_dict(self):
            return {"history": np.zeros(3)}

        def load_state_dict(self, state):
            pass

    trainer = Trainer(tiny_config(epochs=2), tmp_path, device="cpu", progress=False)
    trainer.baseline = MeanBaseline()
    trainer.fit()
    stored = read_checkpoint(tmp_path / "last.pt")
    assert stored["epoch"] == 2 and stored["log"][-1]["baseline_replaced"] is False
    assert torch.equal(stored["baseline"]["history"], torch.zeros(3, dtype=torch.float64))



class _OwnStatBaseline:
    """A mean baseline that reports a statistic of its own."""

    def __init__(self, stats=lambda valid: {"my_stat": float(valid.mean())}):
        self.stats = stats

    def costs(self, instances, obj):
        return np.full_like(obj, obj.mean())

    def epoch_end(self, policy, valid):
        return self.stats(valid)

    def state_dict(self):
        return {}

    def load_state_dict(self, state):
        pass


def test_regression_a_custom_baseline_s_own_statistics_are_logged(tmp_path):
    # log.csv's writer refused the key ('dict contains fields not in fieldnames'),
    # after every epoch; None crashed too ("'NoneType' object is not a mapping")
    import csv

    trainer = Trainer(tiny_config(epochs=2), tmp_path, device="cpu", progress=False)
    trainer.baseline = _OwnStatBaseline()
    trainer.fit()
    rows = list(csv.DictReader((tmp_path / "log.csv").open()))
    assert list(rows[0])[-1] == "my_stat" and rows[0]["my_stat"] == ""  # (imitation epoch)
    assert float(rows[1]["my_stat"]) == pytest.approx(float(rows[1]["valid_obj"]))
    rl_only = tiny_config(epochs=1, imitation_epochs=0)  # (one RL epoch: epoch_end runs)
    quiet = Trainer(rl_only, tmp_path / "q", device="cpu", progress=False)
    quiet.baseline = _OwnStatBaseline(lambda valid: None)
    assert len(quiet.fit().log) == 1
    from evrp_eps.learning.train import _epoch_stats

    wrong = Trainer(rl_only, tmp_path / "w", device="cpu", progress=False)
    wrong.baseline = _OwnStatBaseline(lambda v: [1.0])
    with pytest.raises(TypeError, match="returned a list; it must return a dict of statistics"):
        wrong.fit()
    with pytest.raises(ValueError, match="'valid_obj': a column the trainer writes itself"):
        _epoch_stats({"valid_obj": 0.0, "p_value": 0.5})
    assert _epoch_stats({"p_value": 0.5, 3: 1}) == {"p_value": 0.5, "3": 1}


def test_regression_resuming_with_another_baseline_names_it(tmp_path):
    # a bare KeyError: 'policy' (the rollout baseline read the custom one's state)
    trainer = Trainer(tiny_config(epochs=2), tmp_path, device="cpu", progress=False)
    trainer.baseline = _OwnStatBaseline()
    trainer.fit()
    again = Trainer(tiny_config(epochs=3), tmp_path, device="cpu", progress=False)
    with pytest.raises(CheckpointError, match=r"trained with the baseline "
                       r"\S*test_train._OwnStatBaseline, not evrp_eps.learning.baselines."
                       r"RolloutBaseline; assign that baseline"):
        again.resume()
    again.baseline = _OwnStatBaseline()
    again.resume()
    assert again.fit().log[-1]["epoch"] == 3


def test_a_policy_the_checkpoints_cannot_hold_is_refused_before_training(tmp_path):
    trainer = Trainer(tiny_config(epochs=1), tmp_path, device="cpu", progress=False)
    trainer.policy = torch.nn.Linear(2, 2)
    with pytest.raises(TypeError, match="the policy is a Linear, not a NodeSelector"):
        trainer.fit()


def test_regression_a_new_run_refuses_a_folder_that_holds_one(tmp_path):
    # train() overwrote the run's log and checkpoints without a word
    train(tiny_config(epochs=1), tmp_path, device="cpu", progress=False)
    log = (tmp_path / "log.csv").read_text()
    with pytest.raises(FileExistsError, match="already holds a run .* resume it"):
        train(tiny_config(epochs=1, lr=0.01), tmp_path, device="cpu", progress=False)
    assert (tmp_path / "log.csv").read_text() == log


def test_resume_refuses_a_different_config(tmp_path):
    train(tiny_config(epochs=2), tmp_path, device="cpu", progress=False)
    with pytest.raises(CheckpointError, match="lr"):
        train(tiny_config(epochs=3, lr=0.5), tmp_path, device="cpu", progress=False, resume=True)
    # regression: fewer epochs than done did nothing, and said nothing
    with pytest.raises(CheckpointError, match="it has trained 2 epochs already, more than "
                                              "epochs = 1"):
        train(tiny_config(epochs=1), tmp_path, device="cpu", progress=False, resume=True)


@pytest.mark.parametrize("bad, field", [
    ({"epochs": 0}, "epochs"), ({"imitation_epochs": 9}, "imitation_epochs"),
    ({"baseline": "critic"}, "baseline"), ({"policy": "huge"}, "policy"),
    ({"baseline": "shared", "samples_per_instance": 1}, "samples_per_instance"),
    ({"epochs": True}, "'epochs' = True must be an integer"),
    ({"batch_size": 2.5}, "'batch_size' = 2.5 must be an integer"),
    ({"batch_size": 10**12}, "'batch_size' = 1000000000000 must lie in"),
    ({"lr": float("nan")}, "'lr' = nan must be a finite number > 0"),
    ({"imitation_lr": float("inf")}, "'imitation_lr' = inf"),
    ({"grad_clip": 0.0}, "'grad_clip' = 0.0"),
    ({"seed": -1}, "'seed' = -1 must lie in"),
    # regression: a validation seed above the generators' largest passed the check
    # and failed later, in the generator
    ({"valid_seed": 2**32}, "'valid_seed' = 4294967296 must lie in [0, 4294967295]"),
    ({"presets": ()}, "'presets' = ()"),
    ({"presets": ("syn-ev7",)}, "syn-ev7"),
    ({"horizons_h": (1e6,)}, "horizon 1000000.0 h must be at most 720 h"),
    ({"horizons_h": (-1.0,)}, "'horizons_h' = -1.0"),
    ({"dataset": 5}, "'dataset' = 5"),
    ({"dataset": "set.npz", "horizons_h": (12.0, 24.0)}, "'horizons_h' = (12.0, 24.0) gives "
                                                          "several horizons, but with 'dataset'"),
    ({"teacher": 5}, "'teacher' = 5 must be a path"),
    ({"init_policy": 1.5}, "'init_policy' = 1.5 must be a path"),
    ({"teacher_weight": -1.0}, "'teacher_weight' = -1.0 must be a finite number >= 0"),
    ({"teacher_weight": 0.5}, "teacher_weight = 0.5 needs a teacher folder"),
    ({"policy_overrides": (("embed_dim", 0),)}, "'embed_dim' = 0"),
    ({"policy_overrides": (("tanh_clip", float("nan")),)}, "'tanh_clip' = nan"),
    ({"policy_overrides": (("embed_dims", 8),)}, "unknown field 'embed_dims'; did you mean "
                                                 "'embed_dim'"),
])
def test_bad_train_config_names_the_field(bad, field):
    with pytest.raises(ValueError, match=re.escape(field)) as info:
        tiny_config(**bad)
    assert "\n" not in str(info.value)


def test_regression_lists_and_a_dict_of_overrides_are_taken_as_tuples():
    # regression: a dict of overrides was stored as is and written to checkpoints as
    # lists of letters (from_dict then failed); a list of presets was refused
    config = tiny_config(presets=["syn-bs-8"], policy_overrides={"embed_dim": 8, "n_heads": 2})
    assert config.presets == ("syn-bs-8",)
    assert config.policy_overrides == (("embed_dim", 8), ("n_heads", 2))
    assert TrainConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="'policy_overrides' = 'embed_dim' must be a dict"):
        tiny_config(policy_overrides="embed_dim")


def test_a_stored_train_config_with_an_unknown_field_is_refused():
    stored = {**tiny_config().to_dict(), "learning_rate": 0.1}
    with pytest.raises(ValueError, match="unknown field 'learning_rate'"):
        TrainConfig.from_dict(stored)
    assert TrainConfig.from_dict(tiny_config().to_dict()) == tiny_config()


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


def test_regression_a_dataset_of_mixed_sizes_is_refused_before_the_run_folder_is_made(tmp_path):
    # it failed at the first batch, leaving an empty run folder behind
    from evrp_eps.problem.generators import generate

    mixed = generate("syn-bs-8", 1, seed=0, horizon_h=6.0) + generate("syn-ev6", 1, seed=0)
    with pytest.raises(ValueError, match=r"train_instances: a batch holds instances of one size "
                                         r".* these have 2"):
        Trainer(tiny_config(epochs=1), tmp_path / "run", device="cpu", progress=False,
                train_instances=mixed)
    assert not (tmp_path / "run").exists()


def test_validation_instances_may_be_given(tmp_path):
    # regression: a run on one's own instances was still validated (and its best
    # epoch chosen) on the generated presets
    from evrp_eps.learning.baselines import greedy_obj
    from evrp_eps.problem.datasets import write_dataset
    from evrp_eps.problem.generators import generate

    mine = generate("syn-bs-8", 3, seed=11, horizon_h=5.0)
    result = train(tiny_config(epochs=1, imitation_epochs=1), tmp_path / "a", device="cpu",
                   progress=False, valid_instances=mine)
    best = load_policy(tmp_path / "a" / "best.pt")
    assert result.best_valid_obj == pytest.approx(greedy_obj(best, mine).mean())
    write_dataset(mine, tmp_path / "valid", "v")
    from_file = Trainer(tiny_config(valid_dataset=str(tmp_path / "valid")), tmp_path / "b",
                        device="cpu", progress=False)
    assert [d.name for d in from_file.validation] == [d.name for d in mine]


@pytest.mark.parametrize("kw, error, match", [
    (dict(train_instances=[]), ValueError, "train_instances: no instances to train on"),
    (dict(valid_instances=[]), ValueError, "valid_instances: no instances to validate on"),
    (dict(train_instances="data/"), TypeError, "train_instances = str: give a list"),
    (dict(valid_instances=[None]), TypeError, r"valid_instances\[0\] is a NoneType"),
])
def test_regression_given_instances_that_cannot_train_are_named(tmp_path, kw, error, match):
    # regression: no instances failed inside numpy ("a must be a positive integer")
    with pytest.raises(error, match=match):
        Trainer(tiny_config(), tmp_path / "run", device="cpu", progress=False, **kw)


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(progress="no"), TypeError, "train: progress = 'no' must be True or False"),
    (dict(device=None), TypeError, "device = None must be 'auto', 'cpu' or 'cuda"),
    (dict(config={"epochs": 2}), TypeError, "train: config = {'epochs': 2} must be a "
                                            "TrainConfig")])
def test_regression_bad_train_arguments_are_named(tmp_path, kwargs, error, match):
    # progress="no" showed the bars; None and a dict: AttributeErrors from inside
    args = {"config": tiny_config(epochs=1), "out_dir": tmp_path, "device": "cpu", **kwargs}
    with pytest.raises(error, match=re.escape(match)):
        train(**args)
    assert not (tmp_path / "last.pt").exists()
