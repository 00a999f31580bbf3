"""The world interface: what the simulator, the prover and the symbolic path ask of a world.

A world is a batch of scenarios (one per row, batch axis first; under the interval backend one
parameter box per row) of one case: the ego's dynamics and the other vehicles' motion.  It
holds no state of its own: the state type ``S`` is its own (an immutable dataclass of
batch-shaped values), handed back and forth.  ``Case.build`` returns a world complete, with
nothing attached afterwards.  The two worlds are :class:`models.world.ExactWorld` (default
profile, every backend) and :class:`models.reference_world.ReferenceWorld` (jrc profile, numpy).

The protocol is kept small on purpose: it is what today's two worlds share.  It will grow with
recorded scenarios (highD replays, other vehicles from measured tracks) and with the
certification of every model (what the prover now reads of the exact world's scripted
vehicles: their shapes and monotonicity facts).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from models.base import EgoObs, TargetObs
from models.controller import Command, Controller, ControllerState
from models.measures.recorder import Recorder
from models.ops import Ops, Value

S = TypeVar("S")
"""The world's state type."""

Rows = NDArray[np.bool_]
"""One flag per scenario of the batch (numeric backend)."""


class World(Protocol[S]):
    """A batch of scenarios the closed loop runs in."""

    @property
    def freq(self) -> float:
        """Hz, the sample and control rate (dt = 1 / freq)."""
        ...

    @property
    def n_steps(self) -> int:
        """Steps of the run (samples 0 … n_steps)."""
        ...

    @property
    def plan_speed(self) -> Value:
        """m/s, the ego's planned speed per scenario (also the batch's shape)."""
        ...

    @property
    def extra(self) -> Mapping[str, np.ndarray]:
        """Per-scenario outputs the case computes up front (numeric backend; e.g. the cut-out
        leader's own crash), stored next to the measures."""
        ...

    # -- dynamics (every backend) --------------------------------------------------------------
    def initial(self, ops: Ops) -> S:
        """The state at sample 0."""
        ...

    def observe(self, ops: Ops, state: S, k: int) -> tuple[EgoObs, list[TargetObs]]:
        """What the ego's model sees at sample k: itself, and every other vehicle in order."""
        ...

    def advance(self, ops: Ops, state: S, k: int, command: Command) -> S:
        """The state at sample k + 1 after the controller's command at step k."""
        ...

    def applied_accel(self, state: S) -> Value:
        """m/s², the ego's mean acceleration over the step that led to ``state``."""
        ...

    # -- batch compaction (numeric and interval backends) --------------------------------------
    def take(self, keep: Any) -> World[S]:
        """The same world for the scenarios ``keep`` (a boolean mask or indices)."""
        ...

    def take_state(self, state: S, keep: Any) -> S:
        """``state`` for the scenarios ``keep``."""
        ...

    # -- the numeric simulator's bookkeeping ----------------------------------------------------
    def finished(self, state: S, k: int, ego: EgoObs, targets: list[TargetObs],
                 controller: Controller, cstate: ControllerState, rec: Recorder) -> Rows:
        """Scenarios whose every measure is final at sample k (they may leave the batch);
        ``ego``/``targets`` are this sample's observation."""
        ...

    def untested(self, state: S, k: int) -> Rows | None:
        """Scenarios whose sample k is outside the run tested for contact (None: none)."""
        ...

    def ends_at(self, k: int) -> Rows | None:
        """Scenarios whose run ends at sample k, before the step (None: none)."""
        ...

    def ended_after(self, state: S, rec: Recorder) -> Rows | None:
        """Scenarios whose run ends after the step that led to ``state`` (None: none)."""
        ...

    def positions(self, ops: Ops, state: S, k: int) -> dict[str, Value]:
        """Absolute positions and speeds at sample k, for traces: ego_x, ego_y, and otherI_x,
        otherI_y, otherI_v per other vehicle I (m, m/s)."""
        ...
