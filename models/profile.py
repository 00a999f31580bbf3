"""Profiles: configurations of the same models and worlds.

``default`` is the physically consistent semantics; ``jrc`` reproduces the JRC-FSM reference
implementation bit for bit.  A profile is configuration, not a fork: every model reads the few
flags below, and the case builds the world the profile names.  Every flag is listed, with its
effect, in docs/profiles.md.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Profile:
    name: str
    #: World arithmetic: "exact" = relative coordinates, exact constant-acceleration
    #: kinematics, closed-form motion of the other vehicles; "reference" = absolute positions,
    #: semi-implicit Euler and the reference's precomputed profiles and evaluation order.
    world: str
    #: Reaction delay counted in unsafe steps only (reference counter, never reset) instead of
    #: real time from the first unsafe verdict.
    delay_counts_unsafe_steps: bool
    #: RSS longitudinal distance clamped at 0 ([.]_+ of the RSS paper).
    rss_clamp_distance: bool
    #: CC perceives the cut-in only at lateral overlap (reference comparison) instead of the
    #: "lane information" distance d_react; uses |gap/dv| and stops the run when TTC > 2 s.
    cc_reference_perception: bool
    #: FSM lateral pre-filter and Reg157 TTC as literal divisions (IEEE inf/nan semantics).
    reference_divisions: bool
    #: Cap the 2-D TTC at 4 s with the reference's forcing rules.
    ttc2d_capped: bool
    #: The run of a scenario ends at its first contact (default) or continues (reference).
    stop_at_contact: bool


DEFAULT = Profile(
    name="default",
    world="exact",
    delay_counts_unsafe_steps=False,
    rss_clamp_distance=True,
    cc_reference_perception=False,
    reference_divisions=False,
    ttc2d_capped=False,
    stop_at_contact=True,
)

JRC = Profile(
    name="jrc",
    world="reference",
    delay_counts_unsafe_steps=True,
    rss_clamp_distance=False,
    cc_reference_perception=True,
    reference_divisions=True,
    ttc2d_capped=True,
    stop_at_contact=False,
)

PROFILES: dict[str, Profile] = {p.name: p for p in (DEFAULT, JRC)}
