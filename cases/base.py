"""Logical scenarios: parameter spaces, named grids, and the interface every case fills in.

Parameters are given at the edges in their display units (km/h for speeds, as the reference;
g for decelerations) and converted to SI exactly once, in :meth:`Parameter.to_si`, with the
reference's arithmetic (``km/h / 3.6``, ``9.81 * g``) so the ``jrc`` profile stays bit-exact.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cases.errors import InputError
from models.base import GRAVITY, FollowingDistance, SafetyModel
from models.ops import Ops
from models.profile import Profile
from models.reference_world import ReferenceState, ReferenceWorld
from models.world import ExactState, ExactWorld
from models.world_interface import World

F64 = NDArray[np.float64]

MAX_SCENARIOS = 20_000_000
"""The largest user grid or sample accepted (about 3 GB of per-scenario results)."""

REFERENCE_FREQ = 10.0
"""Hz, the JRC reference's sample rate (global_parameters.freq)."""


@dataclass(frozen=True)
class Parameter:
    name: str
    unit: str
    """Display unit at the CLI and in grids ("km/h", "m", "m/s", "g", "s", "m/s²")."""
    low: float
    high: float
    description: str
    default: float | None = None
    """Display-unit value taken when a scenario leaves the parameter out (None: required)."""

    def to_si(self, value: Any) -> Any:
        if self.unit == "km/h":
            return value / 3.6
        if self.unit == "g":
            return GRAVITY * value
        return value

    def from_si(self, value: Any) -> Any:
        if self.unit == "km/h":
            return value * 3.6
        if self.unit == "g":
            return value / GRAVITY
        return value

    def check(self, values: Any, where: str = "") -> F64:
        arr = np.asarray(values, dtype=np.float64)
        origin = f" ({where})" if where else ""
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{self.name}{origin}: values must be finite numbers")
        if np.any(arr < self.low) or np.any(arr > self.high):
            bad = arr[(arr < self.low) | (arr > self.high)].ravel()[0]
            raise InputError(
                f"{self.name}{origin}: {bad:g} {self.unit} is outside the case's bounds "
                f"[{self.low:g}, {self.high:g}] {self.unit}"
            )
        return arr


@dataclass(frozen=True)
class ParameterSpace:
    parameters: tuple[Parameter, ...]

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def __getitem__(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise InputError(f"unknown parameter {name!r}; expected one of {', '.join(self.names)}")

    def bounds(self) -> list[tuple[float, float]]:
        return [(p.low, p.high) for p in self.parameters]

    def validate(self, values: Mapping[str, Any], where: str = "") -> dict[str, F64]:
        """Checks names, finiteness and bounds; returns display-unit arrays of equal length."""
        values = {**{p.name: p.default for p in self.parameters
                     if p.default is not None and p.name not in values}, **values}
        missing = [n for n in self.names if n not in values]
        if missing:
            raise InputError(f"missing parameter(s): {', '.join(missing)}")
        unknown = [n for n in values if n not in self.names]
        if unknown:
            raise InputError(
                f"unknown parameter {unknown[0]!r}; expected one of {', '.join(self.names)}"
            )
        arrays = {}
        for n in self.names:
            try:
                arr = np.atleast_1d(self[n].check(values[n], where))
            except (TypeError, ValueError):
                raise InputError(f"{n}: expected numbers") from None
            if arr.ndim != 1:
                raise InputError(f"{n}: expected a number or a one-dimensional list")
            if arr.size == 0:
                raise InputError(f"{n}: no values")
            arrays[n] = arr
        sizes = {a.shape[0] for a in arrays.values()}
        if len(sizes) > 1:
            if len(sizes - {1}) > 1:
                lengths = ", ".join(f"{n}: {a.shape[0]}" for n, a in arrays.items())
                raise InputError(f"parameters of different lengths ({lengths})")
            arrays = {n: a.copy() for n, a in zip(arrays, np.broadcast_arrays(*arrays.values()))}
        return arrays

    def to_si(self, values: Mapping[str, F64]) -> dict[str, F64]:
        return {n: self[n].to_si(np.asarray(values[n], dtype=np.float64)) for n in self.names}


@dataclass(frozen=True)
class Grid:
    """A named grid: one value list per parameter, crossed in the given order, then filtered.

    Values are in display units.  The order of the cross product is the reference's loop
    order, so row k of a sweep is the reference's k-th simulation.
    """

    name: str
    axes: tuple[tuple[str, tuple[float, ...]], ...]
    keep: Callable[[dict[str, F64]], Any] | None = None
    """Vectorised filter over the crossed values (e.g. cut-in slower than the ego)."""
    description: str = ""

    def points(self) -> dict[str, F64]:
        names = [a for a, _ in self.axes]
        mesh = np.meshgrid(*(np.asarray(v, dtype=np.float64) for _, v in self.axes),
                           indexing="ij")
        cols = {n: m.ravel() for n, m in zip(names, mesh)}
        if self.keep is not None:
            mask = np.asarray(self.keep(cols), dtype=bool)
            cols = {n: c[mask] for n, c in cols.items()}
        return cols

    @property
    def size(self) -> int:
        return len(next(iter(self.points().values())))


def float_range(start: float, stop: float, step: float) -> tuple[float, ...]:
    """The float values ``numpy.arange(start, stop, step)`` produces (the reference's grids)."""
    return tuple(float(v) for v in np.arange(start, stop, step))


@dataclass
class Case:
    """A logical scenario: parameter space, grids, and a world builder per profile."""

    name: str
    description: str
    space: ParameterSpace
    grids: dict[str, Grid]
    horizon: float
    """s, default simulated time in the ``default`` profile."""
    map_axes: tuple[str, str] = ("", "")
    """The two parameters of a crash map's axes; the others make the panels."""
    boxes: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)
    """Named parameter boxes (display units), e.g. the hull of the reference grids."""
    supported_models: tuple[str, ...] | None = None
    """None: every model; otherwise the models the case can run (e.g. a following distance)."""
    start_depends_on_model: bool = False
    """The initial scene depends on the model (the leader at its own following distance)."""
    numeric_only: bool = False
    """The case's world runs with the numpy backend only (recorded tracks are tables, not
    closed forms): no interval certification, no symbolic gradient."""

    def build_default(self, ops: Ops, model: SafetyModel, theta: dict[str, Any],
                      freq: float, n_steps: int, rebuild: Rebuild | None) -> ExactWorld:
        """The default-profile world; ``rebuild`` goes to :attr:`ExactWorld.rebuild`."""
        raise NotImplementedError

    def build_reference(self, model: SafetyModel, theta: dict[str, F64],
                        display: dict[str, F64], freq: float) -> ReferenceWorld:
        raise InputError(f"case {self.name} has no jrc profile (the reference has no such "
                         "case)")

    def build(self, ops: Ops, profile: Profile, model: SafetyModel, theta: dict[str, Any],
              display: dict[str, F64] | None, freq: float, n_steps: int) -> World[Any]:
        """The world of ``profile`` for the scenarios ``theta`` (SI) / ``display``."""
        if profile.world == "reference":
            if display is None:
                raise InputError("the jrc profile needs display-unit parameters")
            if freq != REFERENCE_FREQ:
                raise InputError("the jrc profile runs at the reference's 10 Hz (dt = 0.1 s)")
            reference: World[ReferenceState] = self.build_reference(model, theta, display, freq)
            return reference
        exact: World[ExactState] = self._default_world(ops, model, theta, freq, n_steps)
        return exact

    def _default_world(self, ops: Ops, model: SafetyModel, theta: dict[str, Any], freq: float,
                       n_steps: int) -> ExactWorld:
        rebuild = None
        if ops.name in ("numpy", "interval"):
            # Batch compaction builds the same world for the scenarios (boxes) still running.
            rebuild = functools.partial(self._subset_world, ops, model, theta, freq, n_steps)
        return self.build_default(ops, model, theta, freq, n_steps, rebuild)

    def _subset_world(self, ops: Ops, model: SafetyModel, theta: dict[str, Any], freq: float,
                      n_steps: int, keep: Any) -> ExactWorld:
        subset = {k: v[keep] for k, v in theta.items()}
        return self._default_world(ops, model, subset, freq, n_steps)


Rebuild = Callable[[Any], ExactWorld]
"""The world of a case for a subset (a mask or indices) of its batch's scenarios."""


def follower(model: SafetyModel, case: str) -> FollowingDistance:
    """``model`` as a model with a following distance (the cases that start the leader at
    it), or InputError."""
    if not isinstance(model, FollowingDistance):
        raise InputError(f"case {case} starts at the model's own following distance, which "
                         f"{model.name} does not define")
    return model


def parse_box(text: str, space: ParameterSpace) -> dict[str, tuple[float, float]]:
    """``v_ego=70:130,dx0=1:60`` → bounds per parameter (display units); others keep theirs."""
    box = {p.name: (p.low, p.high) for p in space.parameters}
    given: set[str] = set()
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, sep, rng = item.partition("=")
        if not sep:
            raise InputError(f"box entry {item!r}: expected NAME=LOW:HIGH")
        param = space[name.strip()]
        if param.name in given:  # which of the two was meant cannot be guessed
            raise InputError(f"box: {param.name} is given twice")
        given.add(param.name)
        lo_s, sep2, hi_s = rng.partition(":")
        try:
            lo, hi = float(lo_s), float(hi_s) if sep2 else float(lo_s)
        except ValueError:
            raise InputError(f"box entry {item!r}: bounds must be numbers") from None
        param.check([lo, hi], "box")
        if lo > hi:
            raise InputError(f"box entry {item!r}: low bound above high bound")
        box[param.name] = (lo, hi)
    return box


def grid_from_values(name: str, values: Mapping[str, Sequence[float]],
                     space: ParameterSpace) -> Grid:
    """A user grid: every parameter of the space needs a list of values (display units)."""
    missing = [n for n in space.names if n not in values]
    if missing:
        raise InputError(f"grid {name!r}: missing parameter(s) {', '.join(missing)}")
    axes = []
    for n in space.names:
        vals = values[n]
        if isinstance(vals, (int, float)):
            vals = [vals]
        try:
            arr = space[n].check(list(vals), f"grid {name!r}")
        except TypeError:
            raise InputError(f"grid {name!r}: {n} must be a number or a list of numbers") from None
        if arr.size == 0:
            raise InputError(f"grid {name!r}: {n} has no values")
        axes.append((n, tuple(float(v) for v in arr.ravel())))
    extra = [n for n in values if n not in space.names]
    if extra:
        raise InputError(f"grid {name!r}: unknown parameter {extra[0]!r}")
    size = int(np.prod([len(v) for _, v in axes], dtype=np.float64))
    if size > MAX_SCENARIOS:
        raise InputError(f"grid {name!r}: {size:,} scenarios is more than {MAX_SCENARIOS:,}")
    return Grid(name=name, axes=tuple(axes))
