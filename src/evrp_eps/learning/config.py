"""The configurations of the learned node selector and of its training runs.

Both are frozen, validated values with no torch inside, so the command line can
show their defaults and check them without loading PyTorch. Every field is
checked for its type and range when a config is made, whether from code, from
the command line or from a checkpoint; a bad one is a one-line ``ValueError``
naming the field and its value.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from evrp_eps.problem.data import MAX_HORIZON_H
from evrp_eps.problem.generators import MAX_SEED, parse_preset
from evrp_eps.problem.io import short_repr, unknown_field_message

MAX_COUNT = 10**9
"""Upper end of the count fields (epochs, batch sizes, layer widths ...)."""


def _check_int(where: str, name: str, value, low: int, high: int = MAX_COUNT) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{where}: field {name!r} = {short_repr(value)} must be an integer")
    if not low <= value <= high:
        raise ValueError(f"{where}: field {name!r} = {value} must lie in [{low}, {high}]")


def _check_positive(where: str, name: str, value) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 0):
        raise ValueError(f"{where}: field {name!r} = {short_repr(value)} must be a finite "
                         "number > 0")


def _known_fields(cls, where: str, d) -> dict:
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected a mapping of fields, got {short_repr(d)}")
    names = [f.name for f in fields(cls)]
    for key in d:
        if key not in names:
            raise ValueError(unknown_field_message(where, key, names))
    return dict(d)


@dataclass(frozen=True)
class PolicyConfig:
    """Hyper-parameters of :class:`~evrp_eps.learning.policy.NodeSelector`."""

    embed_dim: int = 64
    n_heads: int = 4
    node_layers: int = 2
    ev_layers: int = 1
    ff_dim: int = 128
    tanh_clip: float = 10.0
    inputs: str = "full"
    """'paper' (the paper's inputs) or 'full' (plus the selected EV's relative features)."""
    static_encoder: bool = True
    """Run the node tower once per episode on static features (else every decision)."""

    def __post_init__(self):
        where = "policy config"
        for name in ("embed_dim", "n_heads", "ff_dim"):
            _check_int(where, name, getattr(self, name), 1, 2**16)
        for name in ("node_layers", "ev_layers"):
            _check_int(where, name, getattr(self, name), 0, 64)
        if self.embed_dim % self.n_heads:
            raise ValueError(f"{where}: embed_dim = {self.embed_dim} is not a multiple of "
                             f"n_heads = {self.n_heads}")
        _check_positive(where, "tanh_clip", self.tanh_clip)
        if self.inputs not in ("paper", "full"):
            raise ValueError(f"{where}: field 'inputs' = {short_repr(self.inputs)} must be "
                             "'paper' or 'full'")
        if not isinstance(self.static_encoder, bool):
            raise ValueError(f"{where}: field 'static_encoder' = "
                             f"{short_repr(self.static_encoder)} must be true or false")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "PolicyConfig":
        return cls(**_known_fields(cls, "policy config", d))


CONFIGS = {
    "paper": PolicyConfig(embed_dim=128, n_heads=8, node_layers=2, ev_layers=2, ff_dim=512,
                          inputs="paper", static_encoder=False),
    "fast": PolicyConfig(),
}
"""The named policy configurations (see :mod:`evrp_eps.learning.policy`)."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything that defines a training run (stored in its checkpoints)."""

    presets: tuple[str, ...] = ("syn-ev12", "syn-ev6")
    """Generators cycled over batches; with ``dataset``, they make the validation
    instances only."""
    horizons_h: tuple[float, ...] = (12.0,)
    """Horizons cycled over batches (h); the first is the validation instances'.
    With ``dataset``, the training instances keep their own horizons."""
    dataset: str | None = None
    """Training instances from a file (``evrp-eps generate`` output) instead."""
    epochs: int = 24
    batches_per_epoch: int = 50
    batch_size: int = 64
    """Instances per batch (all ranks together)."""
    imitation_epochs: int = 8
    baseline: str = "rollout"
    """'rollout' (the paper's greedy-rollout baseline with the t-test) or 'shared'."""
    samples_per_instance: int = 4
    """Sampled episodes per instance in REINFORCE batches."""
    lr: float = 1e-4
    imitation_lr: float = 1e-3
    grad_clip: float = 1.0
    seed: int = 1
    valid_size: int = 100
    """Validation instances per preset (seed ``valid_seed``, T = first horizon)."""
    valid_seed: int = 1_000_003
    valid_dataset: str | None = None
    """Validation instances from a file instead of the presets (any sizes, each with its
    own horizon; ``valid_size`` and ``valid_seed`` are then not used)."""
    policy: str = "fast"
    """Named policy config (see :data:`CONFIGS`), changed by ``policy_overrides``."""
    policy_overrides: tuple[tuple[str, object], ...] = ()
    teacher: str | None = None
    """Folder of teacher plan chunks (:mod:`evrp_eps.learning.teacher`): the
    imitation epochs then imitate those plans, on their instances, instead of
    the Saving rule (batches cycle over the instance sizes found there)."""
    teacher_weight: float = 0.0
    """REINFORCE epochs with ``teacher``: add this times the imitation loss of a
    teacher batch to every batch's loss (0: pure REINFORCE)."""
    init_policy: str | None = None
    """Checkpoint whose weights the run starts from, or a bundled policy by name
    ('expert', 'fast'); None: random weights. Its policy config must be this run's."""

    def __post_init__(self):
        where = "train config"
        # lists (and a dict of overrides) are as good as the tuples the fields hold:
        # stored as given, a dict's keys were written to checkpoints letter by letter
        for name in ("presets", "horizons_h"):
            if isinstance(getattr(self, name), list):
                object.__setattr__(self, name, tuple(getattr(self, name)))
        overrides = self.policy_overrides
        if isinstance(overrides, dict):
            object.__setattr__(self, "policy_overrides", tuple(overrides.items()))
        elif isinstance(overrides, (list, tuple)) and all(
                isinstance(kv, (list, tuple)) and len(kv) == 2 for kv in overrides):
            object.__setattr__(self, "policy_overrides", tuple(tuple(kv) for kv in overrides))
        else:
            raise ValueError(f"{where}: field 'policy_overrides' = {short_repr(overrides)} "
                             "must be a dict of policy config fields, or (name, value) pairs")
        for name in ("epochs", "batches_per_epoch", "batch_size", "samples_per_instance",
                     "valid_size"):
            _check_int(where, name, getattr(self, name), 1)
        _check_int(where, "imitation_epochs", self.imitation_epochs, 0)
        if self.imitation_epochs > self.epochs:
            raise ValueError(f"{where}: imitation_epochs = {self.imitation_epochs} must be in "
                             f"[0, epochs = {self.epochs}]")
        for name in ("seed", "valid_seed"):
            _check_int(where, name, getattr(self, name), 0, MAX_SEED)
        for name in ("lr", "imitation_lr", "grad_clip"):
            _check_positive(where, name, getattr(self, name))
        if self.baseline not in ("rollout", "shared"):
            raise ValueError(f"{where}: baseline = {short_repr(self.baseline)} must be "
                             "'rollout' or 'shared'")
        if self.baseline == "shared" and self.samples_per_instance < 2:
            raise ValueError(f"{where}: the shared baseline needs samples_per_instance >= 2")
        if not isinstance(self.presets, tuple) or not self.presets:
            raise ValueError(f"{where}: field 'presets' = {short_repr(self.presets)} must be a "
                             "non-empty list of preset names")
        for p in self.presets:
            if not isinstance(p, str):
                raise ValueError(f"{where}: preset {short_repr(p)} must be a name")
            parse_preset(p)
        if not isinstance(self.horizons_h, tuple) or not self.horizons_h:
            raise ValueError(f"{where}: field 'horizons_h' = {short_repr(self.horizons_h)} must "
                             "be a non-empty list of hours")
        for h in self.horizons_h:
            _check_positive(where, "horizons_h", h)
            if h > MAX_HORIZON_H:
                raise ValueError(f"{where}: horizon {h!r} h must be at most {MAX_HORIZON_H:g} h")
        for name in ("dataset", "valid_dataset"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), str):
                raise ValueError(f"{where}: field {name!r} = {short_repr(getattr(self, name))} "
                                 "must be a path")
        if self.dataset is not None and len(self.horizons_h) > 1:
            # (the training instances keep their own horizons: the rest would be dropped)
            raise ValueError(f"{where}: field 'horizons_h' = {short_repr(self.horizons_h)} "
                             "gives several horizons, but with 'dataset' only the validation "
                             "instances take one: give one")
        for name in ("teacher", "init_policy"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), str):
                raise ValueError(f"{where}: field {name!r} = {short_repr(getattr(self, name))} "
                                 "must be a path")
        if isinstance(self.teacher_weight, bool) or not isinstance(
                self.teacher_weight, (int, float)) or not (
                math.isfinite(self.teacher_weight) and self.teacher_weight >= 0):
            raise ValueError(f"{where}: field 'teacher_weight' = "
                             f"{short_repr(self.teacher_weight)} must be a finite number >= 0")
        if self.teacher_weight and self.teacher is None:
            raise ValueError(f"{where}: teacher_weight = {self.teacher_weight} needs a teacher "
                             "folder")
        if self.policy not in CONFIGS:
            raise ValueError(f"{where}: policy = {short_repr(self.policy)}; known: "
                             f"{sorted(CONFIGS)}")
        self.policy_config()  # checks the overrides

    def policy_config(self) -> PolicyConfig:
        base = CONFIGS[self.policy].to_dict()
        return PolicyConfig.from_dict({**base, **dict(self.policy_overrides)})

    def to_dict(self) -> dict:
        d = asdict(self)
        d["presets"] = list(self.presets)
        d["horizons_h"] = list(self.horizons_h)
        d["policy_overrides"] = [list(kv) for kv in self.policy_overrides]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        """The config stored by :meth:`to_dict` (e.g. in a checkpoint); unknown fields
        are an error."""
        d = _known_fields(cls, "train config", d)
        for name in ("presets", "horizons_h", "policy_overrides"):
            if name in d:
                if not isinstance(d[name], (list, tuple)):
                    raise ValueError(f"train config: field {name!r} = {short_repr(d[name])} "
                                     "must be a list")
                d[name] = tuple(tuple(kv) if name == "policy_overrides" and isinstance(
                    kv, (list, tuple)) else kv for kv in d[name])
        return cls(**d)


__all__ = ["CONFIGS", "MAX_COUNT", "PolicyConfig", "TrainConfig"]
