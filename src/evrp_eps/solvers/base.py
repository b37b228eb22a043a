"""The solver interface: typed solvers, one ``solve`` entry point, a frozen ``Result``.

A solver is a frozen dataclass of its typed parameters, registered under a name::

    >>> import evrp_eps as ee
    >>> result = ee.solve(data, ee.Random(samples=1280), stop=ee.MaxRuntime(5), seed=0)
    >>> result.metrics.obj, result.stats.samples                    # doctest: +SKIP

Unknown or misspelled parameters raise :class:`UnknownOptionError` naming them
and listing the valid ones. Solver *strings* (``"random:12800"``, as the command
line takes them) are read by :func:`parse_solver` and nowhere else.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import importlib
import math
import numbers
import sys
import time
import types
import typing
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import ClassVar

import numpy as np

from evrp_eps.problem.data import ProblemData
from evrp_eps.problem.io import check_flag, unknown_field_message
from evrp_eps.problem.generators import MAX_SEED  # (one largest seed: generators and solvers)
from evrp_eps.simulation.batch import same_size_groups
from evrp_eps.simulation.record import EpisodeRecord
from evrp_eps.solvers.stop import Progress, StoppingCriterion, stop_reason_text


class StopIgnoredWarning(UserWarning):
    """A stopping criterion given to a solver that does not read it (it builds one
    plan, or reads only part of the criterion): the criterion has no effect."""


class UnknownOptionError(TypeError, ValueError):
    """A solver was given a parameter it does not have."""


# ------------------------------------------------------------------- results
@dataclass(frozen=True)
class Metrics:
    """The metrics of one plan, as the simulator computes them."""

    dist_km: float
    """Mean km driven per EV within [0, T]."""
    down: float
    """Time-averaged number of down BSs over [0, T]."""
    obj: float
    """dist_km / L + alpha * down / n_bs (minimised)."""

    @classmethod
    def from_row(cls, row) -> "Metrics":
        return cls(float(row[0]), float(row[1]), float(row[2]))

    def to_dict(self) -> dict[str, float]:
        return {"dist_km": self.dist_km, "down": self.down, "obj": self.obj}


STATS_KINDS: dict[str, type["Stats"]] = {}


@dataclass(frozen=True)
class Stats:
    """What a solver reports besides its plan; subclasses add typed fields.

    Each subclass names its ``kind`` (the key in solution files)."""

    kind: ClassVar[str] = "none"

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        # the kind is the key solution files store the stats under: one class each
        if "kind" not in cls.__dict__:
            raise TypeError(f"{cls.__name__}: a Stats subclass names its own kind "
                            "(kind: ClassVar[str] = '...'), under which solution files store it")
        old = STATS_KINDS.get(cls.kind)
        if old is not None and (old.__module__, old.__qualname__) != (cls.__module__,
                                                                     cls.__qualname__):
            raise TypeError(f"{cls.__name__}: the Stats kind {cls.kind!r} is taken by "
                            f"{old.__module__}.{old.__qualname__}")
        STATS_KINDS[cls.kind] = cls

    def to_dict(self) -> dict:
        return {"kind": self.kind, **dataclasses.asdict(self)}

    @classmethod
    def from_dict(cls, raw: dict) -> "Stats":
        """The inverse of :meth:`to_dict` (fields of the subclass only)."""
        return cls(**cls.checked_fields(raw))

    @classmethod
    def checked_fields(cls, raw: dict) -> dict:
        """The fields of ``raw`` that ``cls`` has, those of a plain type (int, float,
        str, bool) checked; a float written as null (a solution file's NaN or
        infinity) reads as NaN, and a tuple (JSON has lists only) as a tuple again.
        Raises ValueError naming a field of the wrong type. (A dict's keys come back
        as strings: a field meant to round-trip has str keys.)"""
        out = {}
        for f in fields(cls):
            if f.name not in raw:
                continue
            value, kind = raw[f.name], f.type if isinstance(f.type, str) else f.type.__name__
            if kind == "float" and value is None:
                value = math.nan
            if kind.lower().startswith("tuple") and isinstance(value, list):
                value = tuple(value)
            ok = {"int": lambda v: isinstance(v, int) and not isinstance(v, bool),
                  "float": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
                  "str": lambda v: isinstance(v, str),
                  "bool": lambda v: isinstance(v, bool)}.get(kind, lambda v: True)(value)
            if not ok:
                raise ValueError(f"stats field {f.name!r} = {value!r:.40} must be "
                                 f"{'an' if kind == 'int' else 'a'} {kind}")
            out[f.name] = value
        return out

    def summary(self) -> str:
        """One line for the solve summary; empty if there is nothing to say."""
        return ""


STATS_KINDS[Stats.kind] = Stats


@dataclass(frozen=True)
class SamplingStats(Stats):
    """Solvers that keep the best of many sampled episodes (Random, RL sampling)."""

    kind: ClassVar[str] = "sampling"
    samples: int
    """Episodes sampled."""
    best_sample: int
    """0-based index of the sample kept (the first of equal obj)."""
    best_found_s: float
    """Seconds into the solve at which the kept sample was found."""
    stopped_by: str
    """What ended the sampling: 'samples' (the solver's own count), 'stop' (the
    criterion) or 'interrupt' (a Ctrl-C, see :func:`~evrp_eps.solvers.stop.stop_on_interrupt`)."""

    def summary(self) -> str:
        return (f"sampled   {self.samples} episodes (stopped by "
                f"{stop_reason_text(self.stopped_by)}); best is "
                f"#{self.best_sample}, found after {self.best_found_s:.3g} s")


@dataclass(frozen=True)
class ReplayStats(Stats):
    """A plan replayed in the simulator."""

    kind: ClassVar[str] = "replay"
    skipped: int = 0
    """Plan nodes passed over because they were not visitable when their turn came."""

    def summary(self) -> str:
        return f"replay    {self.skipped} plan node(s) skipped" if self.skipped else ""


@dataclass(frozen=True)
class Result:
    """A plan for every EV, its simulated record and metrics, and what the solver says."""

    data: ProblemData
    solver: str
    """Label of the solver and its main parameter, e.g. ``'random:12800'``."""
    seed: int
    plan: tuple[tuple[int, ...], ...]
    """Per-EV node sequences (node indices: BSs first, then CSs)."""
    metrics: Metrics
    record: EpisodeRecord
    runtime_s: float
    """Wall-clock seconds the solver took for this instance."""
    stats: Stats = field(default_factory=Stats)


def results_from_simulator(sim, metrics: np.ndarray, solver: str, seed: int, seconds: float,
                           stats: Stats | Sequence[Stats] | None = None) -> list[Result]:
    """One Result per episode of a recorded simulator (one episode per instance);
    ``seconds`` is split evenly among them."""
    n = sim.n_episodes
    if stats is None or isinstance(stats, Stats):
        stats = [stats or Stats()] * n
    out = []
    for e in range(n):
        rec = sim.record(e)
        out.append(Result(data=rec.data, solver=solver, seed=seed,
                          plan=tuple(tuple(s) for s in rec.plan()),
                          metrics=Metrics.from_row(metrics[e]), record=rec,
                          runtime_s=seconds / n, stats=stats[e]))
    return out


def best_of_samples(samples: int, chunk_size: int, stop: StoppingCriterion | None, draw,
                    probe: int | None = None) -> tuple[object, SamplingStats, Progress]:
    """Draw up to ``samples`` episodes in chunks and keep the lowest obj (ties: the first).

    ``draw(chunk, n)`` samples the ``n`` episodes of chunk number ``chunk`` from
    that chunk's own seeded stream, a shorter chunk drawing the first episodes of
    the full one (so an iteration limit gives what fewer samples give), and
    returns ``(obj (n,), pick)``, where ``pick(i)`` is what to keep of episode
    ``i``. The criterion is checked between chunks (see :meth:`Progress.next_chunk`);
    one episode is drawn whatever it says, so that there is a plan to return (a
    time limit already spent, an iteration limit of 0, a Ctrl-C before the start).
    ``probe``: the first chunk under a time limit (see :meth:`Progress.next_chunk`).
    Returns ``(pick of the best, statistics, progress)``.
    """
    progress = Progress(stop)
    best, chunk = None, 0
    while progress.iterations < samples:
        n = progress.next_chunk(min(chunk_size, samples - progress.iterations), probe)
        if n == 0 and best is None:
            n = 1
        if n == 0:
            break
        obj, pick = draw(chunk, n)
        i = int(np.argmin(obj))
        if progress.improve(obj[i], progress.iterations + i):
            best = pick(i)
        progress.advance(n)
        chunk += 1
    stats = SamplingStats(samples=progress.iterations, best_sample=progress.best_iteration - 1,
                          best_found_s=progress.best_found_s,
                          stopped_by="samples" if progress.iterations >= samples
                          else progress.stop_reason())
    return best, stats, progress


def timed(fn):
    """Run ``fn()`` and return (result, seconds)."""
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start




# ------------------------------------------------------------------- solvers
class Solver:
    """Base of every solver. Subclasses are frozen dataclasses of typed parameters
    (register them with :func:`register`) and implement :meth:`solve_batch`."""

    name: ClassVar[str] = ""
    """Registry name (``'random'``)."""
    description: ClassVar[str] = ""
    shorthand: ClassVar[str | None] = None
    """Parameter set by ``NAME:VALUE`` in solver strings (``random:1280`` -> samples)."""
    aliases: ClassVar[tuple[str, ...]] = ()
    uses_stop: ClassVar[bool] = False
    """Whether the solver honours a stopping criterion (sampling, search, CP)."""
    stop_note: ClassVar[str] = ""
    """Said after "stops at --time-limit" in ``evrp-eps solvers`` (e.g. which forms)."""

    def __post_init__(self) -> None:
        check_types(self)
        self.validate()

    def validate(self) -> None:
        """Check parameter values (ranges); raise ValueError naming the field."""

    @classmethod
    def check_class(cls) -> None:
        """Check, when the class is registered, what a subclass must define; raise
        TypeError naming it (a rule solver's compiled ``rollouts``, say)."""

    def takes_stop(self) -> bool:
        """Whether this solver, with these options, reads its stopping criterion: the
        class's ``uses_stop``, unless its options make it build one plan (``rl``'s
        greedy decoding)."""
        return self.uses_stop

    def stops_on_interrupt(self) -> bool:
        """Whether a first Ctrl-C inside :func:`~evrp_eps.solvers.stop.stop_on_interrupt`
        ends this solver's work early with its best plan so far (it checks its
        criterion as it goes). False for solvers that build one plan."""
        return False

    def solves_together(self) -> bool:
        """Whether :meth:`solve_batch` plays several instances at once, faster than
        one by one (rule solvers, rl greedy decoding). Solvers that take one
        instance at a time anyway return False, and
        :func:`~evrp_eps.evaluation.evaluate` then keeps each result as it comes,
        so that an interruption loses only the instance in progress."""
        return False

    shorthand_default_hidden: ClassVar[bool] = False
    """Label ``rl`` rather than ``rl:0`` when the shorthand parameter has its default."""

    @property
    def label(self) -> str:
        """How results and tables name this solver: ``name[:shorthand value]``."""
        if self.shorthand is None:
            return self.name
        value = getattr(self, self.shorthand)
        if self.shorthand_default_hidden and value == type(self).__dataclass_fields__[
                self.shorthand].default:
            return self.name
        return f"{self.name}:{value:g}" if isinstance(value, float) else f"{self.name}:{value}"

    def solve_batch(self, instances: Sequence[ProblemData], stop: StoppingCriterion | None,
                    seed: int, progress: bool) -> list[Result]:
        """Solve same-sized instances (the criterion applies to each instance on its own)."""
        raise NotImplementedError

    def warm_up(self, data: ProblemData) -> None:
        """Load or compile what the solver needs, so that timing measures solving only."""


SOLVERS: dict[str, type[Solver]] = {}
"""Registered solver classes by name."""
PLUGINS: dict[str, str] = {"rl": "evrp_eps.learning.solver"}
"""Solvers registered by a module imported on first use (torch is heavy)."""
ALIASES: dict[str, str] = {}
"""Other names of registered solvers."""


def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _check_value(owner: str, name: str, tp, value):
    """``value`` checked against the annotation ``tp``; ints are accepted as floats."""
    origin = typing.get_origin(tp)
    if origin is typing.Literal:
        if value not in typing.get_args(tp):
            raise ValueError(f"{owner}: {name} = {value!r} must be one of "
                             + ", ".join(repr(a) for a in typing.get_args(tp)))
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _check_value(owner, name, a, value)
            except (TypeError, ValueError) as exc:
                errors.append(exc)
        raise errors[0] if len(errors) == 1 else TypeError(
            f"{owner}: {name} = {value!r} must be "
            + " or ".join(_type_name(a) for a in args))
    if tp is float:  # (numpy's numbers too: a value read from an array is one)
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
            raise TypeError(f"{owner}: {name} = {value!r} must be a number")
        if not math.isfinite(value):  # (no option means "no limit" by infinity: None does)
            raise ValueError(f"{owner}: {name} = {value!r} must be finite")
        return float(value)
    if tp is int:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
            raise TypeError(f"{owner}: {name} = {value!r} must be an integer")
        return int(value)
    if tp is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{owner}: {name} = {value!r} must be true or false")
        return bool(value)
    if tp is str:
        if not isinstance(value, str):
            raise TypeError(f"{owner}: {name} = {value!r} must be a string")
        return value
    if origin is tuple:  # tuple[X, ...] or tuple[X, Y]: each item checked, kept a tuple
        args = typing.get_args(tp)
        if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list)):
            raise TypeError(f"{owner}: {name} = {value!r} must be a tuple")
        items = args[:1] * len(value) if len(args) == 2 and args[1] is Ellipsis else args
        if len(items) != len(value):
            raise ValueError(f"{owner}: {name} = {value!r} must hold {len(items)} items")
        return tuple(_check_value(owner, f"{name}[{n}]", a, v)
                     for n, (a, v) in enumerate(zip(items, value)))
    return value


def check_types(solver: Solver) -> None:
    """Check (and normalise: int -> float) every parameter against its annotation."""
    hints = typing.get_type_hints(type(solver))
    for f in fields(solver):
        value = _check_value(solver.name or type(solver).__name__, f.name, hints[f.name],
                             getattr(solver, f.name))
        object.__setattr__(solver, f.name, value)


def option_names(cls: type[Solver]) -> list[str]:
    return [f.name for f in fields(cls)]


def unknown_option(cls: type[Solver], name: str) -> UnknownOptionError:
    valid = option_names(cls)
    close = difflib.get_close_matches(name, valid, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    listing = ", ".join(valid) if valid else "none"
    return UnknownOptionError(f"solver {cls.name!r} has no option {name!r}{hint}; "
                              f"its options: {listing}")


def _check_names(cls: type[Solver]) -> None:
    """A solver's name and aliases are what solver strings (``NAME:VALUE``, read in
    lower case) can reach, and no other solver's: a plug-in named ``greedy`` would
    replace the built-in one everywhere. The same class registered again (a module
    or a notebook cell run twice) replaces itself."""
    for label in (cls.name, *cls.aliases):
        if not isinstance(label, str) or not label or label != label.strip().lower() \
                or ":" in label:
            raise ValueError(f"register: {cls.__name__}: solver name {label!r} must be a "
                             "lower-case string without ':' or surrounding spaces (solver "
                             "strings are read as NAME:VALUE, in lower case)")
        owner = SOLVERS.get(ALIASES.get(label, label))
        if owner is None and label in PLUGINS and PLUGINS[label] != cls.__module__:
            owner_text = f"the plug-in in {PLUGINS[label]}"
        elif owner is not None and (owner.__module__, owner.__qualname__) != (
                cls.__module__, cls.__qualname__):
            owner_text = f"{owner.__qualname__} ({owner.__module__})"
        else:
            continue
        raise ValueError(f"register: {cls.__name__}: the solver name {label!r} is taken by "
                         f"{owner_text}; choose another name")


_SolverT = typing.TypeVar("_SolverT", bound=Solver)

if sys.version_info >= (3, 11):
    from typing import dataclass_transform
else:  # pragma: no cover  (type checkers read the branch above)
    def dataclass_transform(**_options):
        return lambda decorator: decorator


@dataclass_transform(kw_only_default=True, frozen_default=True)
def register(cls: type[_SolverT]) -> type[_SolverT]:
    """Class decorator: make ``cls`` a frozen keyword-only dataclass (unless it
    already is one), reject unknown parameters by name, and register it."""
    if not (isinstance(cls, type) and issubclass(cls, Solver)):
        raise TypeError(f"register: {cls!r} is not a Solver subclass")
    if not cls.name:
        raise ValueError(f"register: {cls.__name__} has no name")
    if "aliases" not in cls.__dict__:  # (a subclass of a built-in solver is another solver)
        cls.aliases = ()
    _check_names(cls)
    if "__dataclass_fields__" not in cls.__dict__:
        cls = dataclass(frozen=True, kw_only=True)(cls)
    if not cls.__dataclass_params__.frozen:  # (solvers are values: options never change)
        raise TypeError(f"register: {cls.__name__} is a dataclass that is not frozen; "
                        "leave @dataclass out (register makes it one) or give frozen=True")
    if cls.solve_batch is Solver.solve_batch:
        raise TypeError(f"register: {cls.__name__} does not define solve_batch (the method "
                        "that solves; see Solver.solve_batch)")
    cls.check_class()
    fields = {f.name for f in dataclasses.fields(cls)}  # (ClassVars are not fields)
    for attr in ("name", "aliases", "description", "shorthand"):
        if attr in fields:  # annotated, it would become an option (and get past the names)
            raise TypeError(f"register: {cls.__name__}: {attr!r} is a class attribute, not "
                            f"an option: write it without a type, or as ClassVar")
    init = cls.__init__
    valid = set(option_names(cls))
    if cls.shorthand is not None and cls.shorthand not in valid:
        raise TypeError(f"register: {cls.__name__}: shorthand = {cls.shorthand!r} is not one "
                        f"of its options ({', '.join(sorted(valid)) or 'none'})")

    @functools.wraps(init)
    def __init__(self, *args, **kwargs):
        for key in kwargs:
            if key not in valid:
                raise unknown_option(type(self), key)
        init(self, *args, **kwargs)

    cls.__init__ = __init__
    SOLVERS[cls.name] = cls
    for alias in cls.aliases:
        ALIASES[alias] = cls.name
    return cls


ENTRY_POINT_GROUP = "evrp_eps.solvers"
"""Installed packages name their solvers here: an entry point ``NAME = "module"`` whose
module registers the solver ``NAME`` when imported (see :func:`solver_class`)."""


@functools.cache
def installed_plugins() -> dict[str, str]:
    """Solver names -> modules, from the entry points of installed packages (group
    :data:`ENTRY_POINT_GROUP`); a name the package itself uses is not taken."""
    from importlib.metadata import entry_points

    found = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        name = ep.name.strip().lower()
        if name not in PLUGINS and name not in SOLVERS and name not in ALIASES:
            found[name] = ep.value.partition(":")[0].strip()
    return found


def solver_class(name: str) -> type[Solver]:
    """The registered class of a solver name or alias. A plug-in's module is imported
    here, on first use: the package's own (``rl``, torch being heavy) and those that
    installed packages name as entry points (:data:`ENTRY_POINT_GROUP`)."""
    key = ALIASES.get(name.strip().lower(), name.strip().lower())
    module = PLUGINS.get(key) or installed_plugins().get(key)
    if key not in SOLVERS and module is not None:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ValueError(f"solver {name!r}: its plug-in module {module!r} does not "
                             f"import ({exc})") from None
        if key not in SOLVERS:
            raise ValueError(f"solver {name!r}: its plug-in module {module!r} registers no "
                             f"solver of that name")
    if key not in SOLVERS:
        names = sorted(set(solver_names()))
        close = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown solver {name!r}{hint}; choose from {', '.join(names)}")
    return SOLVERS[key]


def solver_names(installed: bool = True) -> list[str]:
    """Every solver name, plug-ins included, in registration order (without those of
    installed packages where ``installed`` is False)."""
    extra = (*PLUGINS, *installed_plugins()) if installed else PLUGINS
    return list(SOLVERS) + [n for n in extra if n not in SOLVERS]


def solver_classes() -> list[type[Solver]]:
    """The class of every solver name that can be loaded: a plug-in of an installed
    package whose module does not import is left out, with a warning (one broken
    package must not stop listing or checking the others)."""
    out = []
    for name in solver_names():
        try:
            out.append(solver_class(name))
        except ValueError as exc:
            warnings.warn(str(exc), stacklevel=2)
    return out


_SCALAR_WORDS = {bool: "true/false", int: "an integer", float: "a number"}


def _parse_scalar(tp, text: str):
    """``text`` as one value of the plain type ``tp`` (bool, int, float, str or a
    Literal, whose value is checked on construction); ValueError where it is not."""
    if tp is bool:
        if text.lower() in ("true", "yes", "1", "on", "false", "no", "0", "off"):
            return text.lower() in ("true", "yes", "1", "on")
        raise ValueError(text)
    if tp in (int, float):
        return tp(text)
    if tp is str or typing.get_origin(tp) is typing.Literal:
        return text
    raise ValueError(text)  # (a type the command line cannot write)


def parse_value(cls: type, name: str, text: str, where: str | None = None):
    """A field value given as text (command line): typed by the field's annotation.
    ``cls`` is a solver class or another dataclass of options (a policy
    configuration); ``where`` begins its errors (default: ``solver 'NAME'``)."""
    if name not in option_names(cls):
        if where is None:
            raise unknown_option(cls, name)
        raise ValueError(unknown_field_message(where, name, option_names(cls)))
    tp = typing.get_type_hints(cls)[name]
    args = [a for a in typing.get_args(tp) if a is not type(None)] or [tp]
    if typing.get_origin(tp) is typing.Literal:
        return text
    if type(None) in typing.get_args(tp) and text.lower() in ("none", "null"):
        return None
    if typing.get_origin(tp) is tuple:  # comma-separated items: "1,2.5"
        items = typing.get_args(tp) or (str, Ellipsis)
        parts = [p.strip() for p in text.split(",") if p.strip()]
        # (tuple[X, ...]: each an X; tuple[X, Y]: by place, the count checked on
        # construction)
        kinds = items[:1] * len(parts) if items[-1] is Ellipsis else \
            [*items, *items[-1:] * len(parts)][:len(parts)]
        parsed = []
        for part, item in zip(parts, kinds):
            try:
                parsed.append(_parse_scalar(item, part))
            except ValueError:
                raise ValueError(f"{where or f'solver {cls.name!r}'}: {name} = {text!r}: "
                                 f"item {part!r} must be "
                                 f"{_SCALAR_WORDS.get(item, _type_name(item))}") from None
        return tuple(parsed)
    for a in args:  # (the first type the text reads as: int before float in int | float)
        try:
            return _parse_scalar(a, text)
        except ValueError:
            pass
    what = " or ".join(_SCALAR_WORDS.get(a, _type_name(a)) for a in args)
    raise ValueError(f"{where or f'solver {cls.name!r}'}: {name} = {text!r} must be {what}")


def parse_solver(text: str | Solver, **options) -> Solver:
    """``'random:1280'`` -> ``Random(samples=1280)``; ``options`` set further parameters.

    The one place where solver strings are read (the CLI and ``evaluate`` use it).
    A :class:`Solver` passes through (with ``options`` applied)."""
    if isinstance(text, Solver):
        return dataclasses.replace(text, **options) if options else text
    if not isinstance(text, str):  # (str(None) is "none", an alias of the no-EV baseline)
        raise TypeError(f"solver = {text!r} must be a Solver or a solver name such as "
                        "'saving' or 'search'")
    name, colon, value = text.strip().partition(":")
    cls = solver_class(name)
    if colon:
        if cls.shorthand is None:
            raise ValueError(f"solver {cls.name!r} takes no ':VALUE' (got {text!r})")
        if cls.shorthand in options:
            raise ValueError(f"solver {text!r}: {cls.shorthand} is given twice")
        options = {cls.shorthand: parse_value(cls, cls.shorthand, value,
                                              f"solver {str(text)!r}"),
                   **options}
    return cls(**options)


# ---------------------------------------------------------------- entry points
def check_seed(seed) -> None:
    """TypeError or ValueError unless ``seed`` is an integer in [0, MAX_SEED]."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed = {seed!r} must be an integer")
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed = {seed!r} must lie in [0, {MAX_SEED}]")


def check_batch_inputs(where: str, instances, stop, seed) -> list[ProblemData]:
    """The ``instances`` as a list, once they, ``stop`` and ``seed`` are checked: a
    TypeError or ValueError naming the bad one (``where`` names the function)."""
    if stop is not None and not isinstance(stop, StoppingCriterion):
        raise TypeError(f"stop = {stop!r} is not a stopping criterion")
    check_seed(seed)
    if isinstance(instances, ProblemData):  # (one instance: solve() is for that)
        raise TypeError(f"{where} takes a list of instances; for one, use solve(data, ...)"
                        if where == "solve_batch" else
                        f"{where} takes a list of instances; for one, give [data]")
    try:
        instances = list(instances)
    except TypeError:
        raise TypeError(f"{where}: instances = {instances!r:.60} must be a list of "
                        "ProblemData") from None
    for n, data in enumerate(instances):
        if not isinstance(data, ProblemData):
            raise TypeError(f"instance {n} is a {type(data).__name__}, not a ProblemData")
    return instances


def solve_batch(instances: Sequence[ProblemData], solver: Solver | str,
                stop: StoppingCriterion | None = None, seed: int = 0,
                progress: bool = False) -> list[Result]:
    """Solve several instances with one solver: same-sized ones batched where the
    solver can; ``stop`` applies to each instance on its own."""
    return _solve_batch(instances, solver, stop, seed, progress)


def _solve_batch(instances, solver, stop, seed, progress) -> list[Result]:
    """:func:`solve_batch`, called by it and by :func:`solve` alike: a warning
    raised here names the line of the user's code that called either."""
    solver = parse_solver(solver)
    check_flag("solve", "progress", progress)
    instances = check_batch_inputs("solve_batch", instances, stop, seed)
    if stop is not None and not solver.takes_stop():  # (it would be dropped unsaid)
        warnings.warn(f"{solver.label} builds one plan and does not read its stopping "
                      f"criterion: {stop!r} has no effect", StopIgnoredWarning, stacklevel=3)
    out: list[Result | None] = [None] * len(instances)
    for idx in same_size_groups(instances):
        batch = [instances[i] for i in idx]
        group = solver.solve_batch(batch, stop, int(seed), progress)
        for i, r in zip(idx, _checked_results(solver, batch, group, int(seed))):
            out[i] = r
    return out  # type: ignore[return-value]


def _checked_results(solver: Solver, instances: list[ProblemData], results,
                     seed: int) -> list[Result]:
    """What ``solver.solve_batch`` returned, checked: one :class:`Result` per instance,
    each of its own instance, labelled with the solver and the seed. A solver from
    outside this package (a plug-in) also has its plans replayed in the simulator,
    which must give the metrics it reports: a table never shows figures that no plan
    of the rules reaches. RuntimeError naming the solver otherwise."""
    who = f"solver {solver.label!r} ({type(solver).__qualname__}.solve_batch)"
    if not isinstance(results, Sequence) or len(results) != len(instances):
        count = len(results) if isinstance(results, Sequence) else type(results).__name__
        raise RuntimeError(f"{who} returned {count} results for {len(instances)} instances; "
                           "it must return one Result per instance, in their order")
    plug_in = not type(solver).__module__.startswith("evrp_eps.")
    out = []
    for n, (data, r) in enumerate(zip(instances, results)):
        if not isinstance(r, Result):
            raise RuntimeError(f"{who} returned a {type(r).__name__} for instance {n}, not a "
                               "Result")
        if r.data is not data:
            raise RuntimeError(f"{who} returned for instance {n} ({data.name or 'unnamed'}) a "
                               f"result of another instance ({r.data.name or 'unnamed'})")
        if plug_in:
            from evrp_eps.solvers.replay import replay  # (replay builds on this module)

            played = replay(data, r.plan).metrics
            if not all(math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9) for a, b in zip(
                    dataclasses.astuple(played), dataclasses.astuple(r.metrics))):
                raise RuntimeError(
                    f"{who} reports obj {r.metrics.obj:.6g} (dist {r.metrics.dist_km:.6g} km, "
                    f"down {r.metrics.down:.6g}) for instance {n} ({data.name or 'unnamed'}), "
                    f"but its plan replays to obj {played.obj:.6g} (dist "
                    f"{played.dist_km:.6g} km, down {played.down:.6g}): a result carries the "
                    "simulator's metrics of its plan")
        if r.solver != solver.label or r.seed != seed:
            r = dataclasses.replace(r, solver=solver.label, seed=seed)
        out.append(r)
    return out


def solve(data: ProblemData, solver: Solver | str, stop: StoppingCriterion | None = None,
          seed: int = 0, progress: bool = False) -> Result:
    """Solve one instance; ``solver`` is a :class:`Solver` (or a solver string)."""
    if not isinstance(data, ProblemData):
        raise TypeError(f"solve takes one instance (a ProblemData), not a "
                        f"{type(data).__name__}; for several, use solve_batch")
    return _solve_batch([data], solver, stop, seed, progress)[0]


__all__ = ["ALIASES", "ENTRY_POINT_GROUP", "Metrics", "PLUGINS", "ReplayStats", "Result",
           "SOLVERS", "SamplingStats",
           "Solver", "Stats", "StopIgnoredWarning", "UnknownOptionError", "parse_solver", "parse_value", "register",
           "solve", "solve_batch", "solver_class", "solver_classes", "solver_names"]
