"""Training the node selector: imitation warm start, then REINFORCE.

Each epoch is ``batches_per_epoch`` batches. The first ``imitation_epochs``
epochs teach the policy a teacher's choices (teacher forcing, cross-entropy
per decision): the Saving rule's, or with ``teacher`` the plans in a folder of
teacher chunks (:mod:`teacher`, e.g. the search's: expert iteration). The
remaining epochs run REINFORCE against a baseline (:mod:`baselines`), plus
``teacher_weight`` times the imitation loss of a teacher batch if set. A run
starts from random weights or from ``init_policy``'s. After
every epoch the policy is decoded greedily on the validation instances; the
best epoch is kept in ``best.pt``.

Nothing is lost on interruption: after every epoch ``last.pt`` (model,
optimiser, baseline, log) is written atomically, and ``--resume`` carries on
from it. Every random draw of batch ``b`` of epoch ``t`` (instances, sampled
actions) is seeded from ``(seed, t, b, rank)``, so a resumed run takes
exactly the steps the uninterrupted run would have.

Under ``torchrun`` (``WORLD_SIZE`` > 1) the model is wrapped in PyTorch DDP:
each rank plays its own share of every batch and gradients are averaged.
"""

from __future__ import annotations

import csv
import io
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel
from tqdm.auto import tqdm

from evrp_eps.learning.baselines import greedy_obj, make_baseline
from evrp_eps.learning.device import resolve_device
from evrp_eps.learning.checkpoint import (CheckpointError, atomic_save, load_state_checked,
                                          plain, policy_payload, read_checkpoint)
from evrp_eps.data import resolve_policy
from evrp_eps.learning.teacher import load_teacher_plans
from evrp_eps.learning.env import EVRPEnv
from evrp_eps.learning.config import TrainConfig
from evrp_eps.learning.policy import NodeSelector
from evrp_eps.problem.io import check_flag
from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.datasets import load_dataset
from evrp_eps.problem.generators import generate

LOG_COLUMNS = ("epoch", "phase", "loss", "train_obj", "teacher_agreement", "valid_obj",
               "best_valid_obj", "baseline_valid_obj", "p_value", "baseline_replaced",
               "episodes", "seconds", "wall_s", "cpu_s")


def _class_name(obj) -> str:
    return f"{type(obj).__module__}.{type(obj).__qualname__}"


def _epoch_stats(stats) -> dict:
    """A baseline's ``epoch_end`` statistics as log columns (None: none); a key
    that names one of the trainer's own columns other than the baseline's is
    refused, since it would overwrite what the trainer measured."""
    if stats is None:
        return {}
    if not isinstance(stats, dict):
        raise TypeError(f"baseline.epoch_end() returned a {type(stats).__name__}; it must "
                        "return a dict of statistics (or None)")
    own = set(LOG_COLUMNS) - {"baseline_valid_obj", "p_value", "baseline_replaced"}
    clash = sorted(str(k) for k in stats if k in own)
    if clash:
        raise ValueError(f"baseline.epoch_end() returned {', '.join(map(repr, clash))}: "
                         "a column the trainer writes itself; name the statistic otherwise")
    return plain({str(k): v for k, v in stats.items()}, "baseline.epoch_end()")


@dataclass
class TrainResult:
    """What a training run gives back: its folder, the epoch whose policy validated
    best (its validation obj) and the log rows (one dict per epoch, as in log.csv)."""

    out_dir: Path
    best_epoch: int
    best_valid_obj: float
    log: list[dict] = field(default_factory=list)

    @property
    def best_path(self) -> Path:
        return self.out_dir / "best.pt"


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


class _Distributed:
    """Rank bookkeeping; a single process is rank 0 of 1."""

    def __init__(self, device: torch.device):
        self.world = int(os.environ.get("WORLD_SIZE", "1"))
        self.rank = int(os.environ.get("RANK", "0"))
        self.enabled = self.world > 1
        if self.enabled and not dist.is_initialized():
            dist.init_process_group("nccl" if device.type == "cuda" else "gloo")

    @property
    def main(self) -> bool:
        return self.rank == 0

    def barrier(self) -> None:
        if self.enabled:
            dist.barrier()

    def mean(self, value: float) -> float:
        if not self.enabled:
            return value
        t = torch.tensor([value], dtype=torch.float64)
        dist.all_reduce(t)
        return float(t.item()) / self.world


def _instances(given, name: str) -> list[ProblemData] | None:
    """``given`` as a list of instances (None stays None); TypeError naming ``name``."""
    if given is None:
        return None
    if isinstance(given, (ProblemData, str, os.PathLike)) or not isinstance(given, Iterable):
        raise TypeError(f"{name} = {type(given).__name__}: give a list of instances (a "
                        "dataset file: evrp_eps.problem.datasets.load_dataset reads it)")
    out = list(given)
    for n, d in enumerate(out):
        if not isinstance(d, ProblemData):
            raise TypeError(f"{name}[{n}] is a {type(d).__name__}, not a ProblemData")
    return out


class Trainer:
    """One training run in ``out_dir`` (see the module docstring). ``train_instances``
    and ``valid_instances`` replace the generated training and validation instances
    (for a run to resume, pass the same again)."""

    def __init__(self, config: TrainConfig, out_dir: str | Path, device: str = "auto",
                 progress: bool = True, train_instances: Sequence[ProblemData] | None = None,
                 verbose: bool = False, valid_instances: Sequence[ProblemData] | None = None):
        if not isinstance(config, TrainConfig):  # (a dict read as one failed deep inside)
            raise TypeError(f"train: config = {config!r:.60} must be a TrainConfig, e.g. "
                            "TrainConfig(epochs=2) or TrainConfig.from_dict(...)")
        for name, flag in (("progress", progress), ("verbose", verbose)):
            check_flag("train", name, flag)
        self.config = config
        self.out_dir = Path(out_dir)
        self.device = resolve_device(device)
        self.dist = _Distributed(self.device)
        if self.dist.enabled and self.device.type == "cuda":
            self.device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
            torch.cuda.set_device(self.device)
        if config.batch_size % self.dist.world:
            raise ValueError(f"batch_size = {config.batch_size} is not divisible by the "
                             f"{self.dist.world} ranks")
        self.progress = progress and self.dist.main
        self.verbose = verbose
        self.train_instances = _instances(train_instances, "train_instances")
        if self.train_instances is None and config.dataset:
            self.train_instances = load_dataset(config.dataset)
        if self.train_instances is not None:
            where = f"training instances {config.dataset}" if train_instances is None \
                and config.dataset else "train_instances"
            if not self.train_instances:
                raise ValueError(f"{where}: no instances to train on")
            sizes = {(d.n_bs, d.n_cs, d.n_ev) for d in self.train_instances}
            if len(sizes) > 1:  # (found here, before the run's folder is made)
                raise ValueError(f"{where}: a batch holds instances of one size (n_bs, n_cs, "
                                 f"n_ev), these have {len(sizes)}: "
                                 f"{', '.join(map(str, sorted(sizes)))}")
        self.validation = _instances(valid_instances, "valid_instances")
        if self.validation is None and config.valid_dataset:
            self.validation = load_dataset(config.valid_dataset)
        if self.validation is not None and not self.validation:
            where = "valid_instances" if valid_instances is not None else \
                f"validation instances {config.valid_dataset}"
            raise ValueError(f"{where}: no instances to validate on")
        torch.manual_seed(_seed(config.seed, 0xC0FFEE))
        self.policy = NodeSelector(config.policy_config()).to(self.device)
        if config.init_policy:
            path = str(resolve_policy(config.init_policy))
            load_state_checked(self.policy, read_checkpoint(path)["state_dict"], path)
        self.teacher_groups = self._teacher_groups() if config.teacher else []
        self.model = self.policy
        if self.dist.enabled:
            ids = [self.device.index] if self.device.type == "cuda" else None
            self.model = DistributedDataParallel(self.policy, device_ids=ids)
        self.optimizer = torch.optim.Adam(self.policy.parameters(), lr=config.lr)
        if self.validation is None:
            self.validation = [d for p in config.presets for d in
                               generate(p, config.valid_size, config.valid_seed,
                                        horizon_h=config.horizons_h[0])]
        self.baseline = None
        self.epoch = 0  # epochs completed
        self.best_valid = float("inf")
        self.best_epoch = 0
        self.log: list[dict] = []

    # ------------------------------------------------------------ data
    def batch_instances(self, epoch: int, b: int) -> list[ProblemData]:
        """This rank's instances of batch ``b`` of epoch ``epoch`` (1-based)."""
        cfg = self.config
        per_rank = cfg.batch_size // self.dist.world
        if self.train_instances is not None:
            rng = np.random.default_rng(_seed(cfg.seed, epoch, b))
            pick = rng.choice(len(self.train_instances), cfg.batch_size,
                              replace=len(self.train_instances) < cfg.batch_size)
            mine = pick[self.dist.rank * per_rank:(self.dist.rank + 1) * per_rank]
            return [self.train_instances[i] for i in mine]
        preset = cfg.presets[b % len(cfg.presets)]
        horizon = cfg.horizons_h[(b // len(cfg.presets)) % len(cfg.horizons_h)]
        return generate(preset, per_rank, _seed(cfg.seed, epoch, b, self.dist.rank),
                        horizon_h=horizon)

    def _teacher_groups(self) -> list[list[tuple[ProblemData, list]]]:
        """The teacher's (instance, plan) pairs, grouped by instance size (a batch
        plays same-sized instances), in a fixed order."""
        groups: dict[tuple[int, int, int], list] = {}
        for chunk in load_teacher_plans(self.config.teacher):
            for data, plan in zip(chunk.instances(), chunk.plans):
                groups.setdefault((data.n_bs, data.n_cs, data.n_ev), []).append((data, plan))
        return [groups[key] for key in sorted(groups)]

    def teacher_batch(self, epoch: int, b: int, salt: int = 0):
        """This rank's (instances, plans) of teacher batch ``b`` of epoch ``epoch``."""
        cfg = self.config
        per_rank = cfg.batch_size // self.dist.world
        group = self.teacher_groups[b % len(self.teacher_groups)]
        rng = np.random.default_rng(_seed(cfg.seed, epoch, b, 0x7EAC, salt))
        pick = rng.choice(len(group), cfg.batch_size, replace=len(group) < cfg.batch_size)
        mine = [group[i] for i in pick[self.dist.rank * per_rank:(self.dist.rank + 1) * per_rank]]
        return [d for d, _ in mine], [p for _, p in mine]

    def _imitation_loss(self, env: EVRPEnv):
        played = self.model(env, "teacher")
        decisions = max(int((played.actions >= 0).sum()), 1)
        return played, -played.log_prob.sum() / decisions

    def _imitating(self, epoch: int) -> bool:
        return epoch <= self.config.imitation_epochs

    # ------------------------------------------------------------ steps
    def _set_lr(self, epoch: int) -> None:
        lr = self.config.imitation_lr if self._imitating(epoch) else self.config.lr
        for g in self.optimizer.param_groups:
            g["lr"] = lr

    def train_batch(self, epoch: int, b: int) -> dict:
        cfg = self.config
        self.model.train()
        self.optimizer.zero_grad(set_to_none=True)
        if self._imitating(epoch):
            if self.teacher_groups:
                instances, plans = self.teacher_batch(epoch, b)
                env = EVRPEnv(instances, teacher_plans=plans)
            else:
                instances = self.batch_instances(epoch, b)
                env = EVRPEnv(instances)
            played, loss = self._imitation_loss(env)
            stats = {"agreement": played.agreement}
        else:
            instances = self.batch_instances(epoch, b)
            s = cfg.samples_per_instance
            env = EVRPEnv(instances, np.repeat(np.arange(len(instances)), s))
            gen = torch.Generator(device=self.device)
            gen.manual_seed(_seed(cfg.seed, epoch, b, self.dist.rank, 7))
            played = self.model(env, "sample", gen)
            base = self.baseline.costs(instances, played.obj)
            adv = torch.as_tensor(played.obj - base, dtype=torch.float32, device=self.device)
            loss = (adv * played.log_prob).mean()
            stats = {"agreement": float("nan")}
            if cfg.teacher_weight:
                taught_on, plans = self.teacher_batch(epoch, b, salt=1)
                taught, imitation = self._imitation_loss(EVRPEnv(taught_on, teacher_plans=plans))
                loss = loss + cfg.teacher_weight * imitation
                stats = {"agreement": taught.agreement}
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.policy.parameters(), cfg.grad_clip)
        self.optimizer.step()
        return {"loss": float(loss.detach()), "obj": float(played.obj.mean()), **stats}

    def validate(self) -> np.ndarray:
        self.policy.eval()
        return greedy_obj(self.policy, self.validation)

    # ------------------------------------------------------------ checkpoints
    def state(self) -> dict:
        return {
            **policy_payload(self.policy, trained_epochs=self.epoch),
            "train_config": self.config.to_dict(),
            # (not part of the config, but they change the float sums: a resumed run
            # takes them too, so it repeats the uninterrupted run's steps exactly)
            "run_settings": {"device": self.device.type, "threads": torch.get_num_threads()},
            "epoch": self.epoch,
            "optimizer": self.optimizer.state_dict(),
            "baseline": (plain(self.baseline.state_dict(), "baseline.state_dict()")
                         if self.baseline is not None else None),
            "baseline_class": _class_name(self.baseline) if self.baseline is not None else "",
            "best_valid_obj": self.best_valid,
            "best_epoch": self.best_epoch,
            "log": self.log,
        }

    def save(self) -> None:
        if not self.dist.main:
            return
        atomic_save(self.state(), self.out_dir / "last.pt")
        buf = io.StringIO()
        # (a baseline of one's own may report statistics of its own: columns after ours)
        extra = [k for row in self.log for k in row if k not in LOG_COLUMNS]
        w = csv.DictWriter(buf, [*LOG_COLUMNS, *dict.fromkeys(extra)])
        w.writeheader()
        w.writerows(self.log)
        tmp = self.out_dir / ".log.csv.tmp"
        tmp.write_text(buf.getvalue())
        os.replace(tmp, self.out_dir / "log.csv")

    def resume(self) -> None:
        """Continue from ``out_dir/last.pt`` (same config; ``epochs`` may grow)."""
        path = self.out_dir / "last.pt"
        state = _training_checkpoint(path)
        stored = TrainConfig.from_dict(state["train_config"])
        mine = self.config.to_dict()
        theirs = stored.to_dict()
        differ = [k for k in mine if k != "epochs" and mine[k] != theirs.get(k)]
        if differ:
            raise CheckpointError(
                f"cannot resume {str(path)!r}: its config differs in "
                + ", ".join(f"{k} (stored {theirs.get(k)!r}, now {mine[k]!r})" for k in differ))
        if int(state["epoch"]) > self.config.epochs:
            raise CheckpointError(
                f"cannot resume {str(path)!r}: it has trained {int(state['epoch'])} epochs "
                f"already, more than epochs = {self.config.epochs}; ask for more epochs to "
                "train on (its best policy is best.pt)")
        load_state_checked(self.policy, state["state_dict"], str(path))
        self.optimizer.load_state_dict(state["optimizer"])
        self.epoch = int(state["epoch"])
        self.best_valid = float(state["best_valid_obj"])
        self.best_epoch = int(state["best_epoch"])
        self.log = list(state["log"])
        if state["baseline"] is not None:
            self._ensure_baseline(fresh=False)
            stored_class = state.get("baseline_class", "")  # (older checkpoints: not known)
            if stored_class and stored_class != _class_name(self.baseline):
                raise CheckpointError(
                    f"cannot resume {str(path)!r}: it was trained with the baseline "
                    f"{stored_class}, not {_class_name(self.baseline)}; assign that baseline "
                    "(trainer.baseline = ...) before resume()")
            self.baseline.load_state_dict(state["baseline"])

    def _ensure_baseline(self, fresh: bool = True) -> None:
        if self.baseline is None:
            cfg = self.config
            self.baseline = make_baseline(cfg.baseline, self.policy,
                                          self.validation if fresh else [],
                                          cfg.samples_per_instance)

    # ------------------------------------------------------------ loop
    def fit(self) -> TrainResult:
        cfg = self.config
        if not isinstance(self.policy, NodeSelector):  # (its checkpoint could not be
            # written: the first epoch's work would be lost at its end)
            raise TypeError(f"train: the policy is a {type(self.policy).__name__}, not a "
                            "NodeSelector: the trainer's checkpoints hold NodeSelector "
                            "policies only; run another policy class with decoding.play")
        self.out_dir.mkdir(parents=True, exist_ok=True)
        for epoch in range(self.epoch + 1, cfg.epochs + 1):
            imitating = self._imitating(epoch)
            if not imitating:
                self._ensure_baseline()
            self._set_lr(epoch)
            start = time.perf_counter()
            cpu_start = time.process_time()
            rows = []
            bar = tqdm(range(cfg.batches_per_epoch), disable=not self.progress, leave=False,
                       desc=f"epoch {epoch}/{cfg.epochs} ({'imitation' if imitating else 'RL'})")
            for b in bar:
                rows.append(self.train_batch(epoch, b))
                bar.set_postfix(loss=f"{rows[-1]['loss']:.4f}", obj=f"{rows[-1]['obj']:.2f}")
            bar.close()
            valid = self.validate()
            info = ({"baseline_valid_obj": float("nan"), "p_value": float("nan"),
                     "baseline_replaced": False} if imitating
                    else _epoch_stats(self.baseline.epoch_end(self.policy, valid)))
            self.epoch = epoch
            if valid.mean() < self.best_valid:
                self.best_valid, self.best_epoch = float(valid.mean()), epoch
                if self.dist.main:
                    atomic_save(policy_payload(self.policy, trained_epochs=epoch,
                                               valid_obj=self.best_valid,
                                               train_config=cfg.to_dict()),
                                self.out_dir / "best.pt")
            seconds = time.perf_counter() - start
            self.log.append({
                "epoch": epoch, "phase": "imitation" if imitating else "rl",
                "loss": self.dist.mean(float(np.mean([r["loss"] for r in rows]))),
                "train_obj": self.dist.mean(float(np.mean([r["obj"] for r in rows]))),
                "teacher_agreement": self.dist.mean(float(np.mean([r["agreement"] for r in rows]))),
                "valid_obj": float(valid.mean()), "best_valid_obj": self.best_valid,
                **info,
                "episodes": cfg.batches_per_epoch * cfg.batch_size
                * (1 if imitating else cfg.samples_per_instance),
                "seconds": seconds,
                "wall_s": (self.log[-1]["wall_s"] if self.log else 0.0) + seconds,
                "cpu_s": time.process_time() - cpu_start,
            })
            self.save()
            self.dist.barrier()
            if self.dist.main and self.verbose:
                last = self.log[-1]
                tqdm.write(f"epoch {epoch}: valid obj {last['valid_obj']:.3f} "
                           f"(best {self.best_valid:.3f} @ {self.best_epoch}), "
                           f"train obj {last['train_obj']:.3f}, {seconds:.0f} s")
        return TrainResult(self.out_dir, self.best_epoch, self.best_valid, self.log)


def _training_checkpoint(path: Path) -> dict:
    state = read_checkpoint(path)
    if "train_config" not in state:
        raise CheckpointError(f"{str(path)!r} is a policy file, not a training checkpoint")
    return state


def stored_train_config(out_dir: str | Path) -> TrainConfig:
    """The config of the run in ``out_dir`` (from its ``last.pt``), to resume it."""
    return TrainConfig.from_dict(_training_checkpoint(Path(out_dir) / "last.pt")["train_config"])


def stored_run_settings(out_dir: str | Path) -> dict:
    """The device type and torch CPU threads the run in ``out_dir`` trained with
    (``{}`` for runs saved before they were stored)."""
    return dict(_training_checkpoint(Path(out_dir) / "last.pt").get("run_settings") or {})


def train(config: TrainConfig, out_dir: str | Path, device: str = "auto", resume: bool = False,
          progress: bool = True, train_instances=None, verbose: bool = False,
          valid_instances=None) -> TrainResult:
    """Train (or resume) a node selector; see :class:`Trainer`. ``progress``
    shows a bar per epoch, ``verbose`` prints one line per epoch. A new run refuses
    an ``out_dir`` that holds one already (its checkpoints and log would be lost)."""
    if not resume and (Path(out_dir) / "last.pt").exists():
        raise FileExistsError(f"{str(out_dir)!r} already holds a run (last.pt): resume it "
                              "(--resume, resume=True) or choose another output folder")
    trainer = Trainer(config, out_dir, device, progress, train_instances, verbose,
                      valid_instances)
    if resume:
        trainer.resume()
    return trainer.fit()
