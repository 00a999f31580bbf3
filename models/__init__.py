"""The world and the drivers: ops backends, kinematics, safety models, simulator, measures.

The models' names (and the planner's, which builds on this package) are given by
``verify.registry``: this package does not import the planner.
"""

from __future__ import annotations

from models.base import SafetyModel
from models.cc_human_driver import CCHumanDriver
from models.fsm import FSM
from models.idm import IDM
from models.rba import RBA, RBAParams
from models.reg157 import Reg157
from models.rss import RSS
from models.ttc_rule import TTCRule

__all__ = ["FSM", "IDM", "RBA", "RSS", "CCHumanDriver", "RBAParams", "Reg157", "SafetyModel",
           "TTCRule"]
