"""The world and the drivers: ops backends, kinematics, safety models, simulator, measures."""

from __future__ import annotations

from models.base import SafetyModel
from models.cc_human_driver import CCHumanDriver
from models.fsm import FSM
from models.reg157 import Reg157
from models.rss import RSS

MODELS: dict[str, type[SafetyModel]] = {
    "RSS": RSS,
    "FSM": FSM,
    "CC_human_driver": CCHumanDriver,
    "Reg157": Reg157,
}
"""Every safety model by its reference name."""

__all__ = ["MODELS", "SafetyModel"]
