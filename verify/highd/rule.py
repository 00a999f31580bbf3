"""What counts as a cut-in in a recording: the constants of the rule (docs/highd.md).

A cut-in is a lane change of a vehicle C into the lane of a follower F after which C and F are
each other's neighbours (F's ``precedingId`` is C and C's ``followingId`` is F: the mutual
preceding/following rule), with C's lane stable for ``MIN_STABLE`` seconds before the change
(in its old lane) and after it (in F's lane), F in its lane over the same time, and C's rear at
most ``MAX_GAP`` ahead of F's front when it enters F's lane.  The stable times keep a vehicle
riding a marking (its laneId flickering) from making events; the gap bound keeps lane changes
far ahead of a vehicle, which it would not see as a cut-in, out.

The traffic generator labels its lane changes with these constants and the extractor applies
them, so both live here.
"""

from __future__ import annotations

MIN_STABLE = 1.0
"""s, the time the cut-in vehicle's lane (and the follower's) stays the same before and after
the lane change."""

MAX_GAP = 100.0
"""m, the largest bumper-to-bumper gap, the cut-in's rear ahead of the follower's front, in the
first frame the cut-in vehicle is in the follower's lane."""
