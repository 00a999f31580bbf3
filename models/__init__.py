"""The world and the drivers: ops backends, kinematics, safety models, simulator, measures."""

from __future__ import annotations

from collections.abc import Callable

from models.base import SafetyModel
from models.cc_human_driver import CCHumanDriver
from models.fsm import FSM
from models.idm import IDM
from models.rba import RBA, RBAParams
from models.reg157 import Reg157
from models.rss import RSS
from models.ttc_rule import TTCRule

MODELS: dict[str, Callable[[], SafetyModel]] = {
    "RSS": RSS,
    "FSM": FSM,
    "CC_human_driver": CCHumanDriver,
    "Reg157": Reg157,
    "IDM": IDM,
    "TTC_rule": TTCRule,
    "RBA": RBA,
}
"""The seven models of the comparison, by name (the reference's names for its four)."""


def _mpc() -> SafetyModel:
    from mpc.planner import MPC  # mpc builds on models: imported when first asked for

    return MPC()


PLANNERS: dict[str, Callable[[], SafetyModel]] = {"MPC": _mpc}
"""Optimising controllers (numeric backend only; see mpc/)."""

REFERENCE_MODELS = ("RSS", "FSM", "CC_human_driver", "Reg157")
"""The models of the JRC reference (the only ones the jrc profile knows)."""

VARIANTS: dict[str, Callable[[], SafetyModel]] = {
    "RBA_brake": lambda: RBA(RBAParams(lane_change=False)),
}
"""Named variants, accepted wherever a model name is (not part of ``all``)."""

__all__ = ["MODELS", "PLANNERS", "REFERENCE_MODELS", "VARIANTS", "SafetyModel"]
