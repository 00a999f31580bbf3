"""The MPC planner's parameters, each with its unit and the reason for its value."""

from __future__ import annotations

from dataclasses import dataclass, field

from models.base import GRAVITY
from models.lane_change import LaneChangeParams


@dataclass(frozen=True)
class MPCParams:
    fine_steps: int = 10
    """Prediction steps of the simulator's 0.1 s first (the braking build-up is resolved as
    the simulator applies it: a coarse first step would cost a lasting speed deficit)."""
    fine_step: float = 0.1
    """s, their length."""
    coarse_steps: int = 16
    """Then steps of ``coarse_step``: 10 × 0.1 + 16 × 0.25 = 5 s, enough to shed 120 km/h
    at 0.774 g (4.4 s)."""
    coarse_step: float = 0.25
    """s."""
    max_decel: float = 0.774 * GRAVITY
    """m/s², strongest braking (0.774 g, as the reference models and the oracle)."""
    max_accel: float = 3.0
    """m/s², acceleration limit: the oracle's (RSS's a_acc), so the planner may pass a cut-in
    wherever physics allows it."""
    max_jerk: float = 50.0
    """m/s³, how fast braking builds up (ours: brake-by-wire systems reach full braking in
    about 0.15 s; far below this the planner would lose to the oracle's instant braking)."""
    max_speed: float = 250.0 / 3.6
    """m/s, the cases' speed bound."""
    d_min: float = 2.0
    """m, minimum standstill gap (IDM's s0, Treiber et al. 2000)."""
    ttc: float = 1.0
    """s, T_ttc: gap >= d_min + T_ttc·Δv keeps the TTC at or above ~1 s when closing (ours:
    half R157's 2 s human TTC, since the planner reacts without delay)."""
    time_headway: float = 0.5
    """s, time-headway term T_h·v (ours: a short automated-driving headway; R157 §5.2.3.3
    asks 1.6 s for steady following, which the slack lets a cut-in violate briefly)."""
    close_up_rate: float = 0.25
    """1/s, behind a slower vehicle the speed reference is its speed plus this times the gap
    beyond d_min + T_h v (ACC's constant-time-gap law; ours: a gap settles with a 4 s time
    constant, and 40 m too many are closed at 10 m/s above the leader's speed).  Without the
    cap the headway's only price is a speed deficit against the plan speed, and the planner
    closes up to d_min behind a slower car."""
    comfort_decel: float = 2.0
    """m/s², the speed reference comes down to a follow speed below the current speed at
    this deceleration (ours: well inside ISO 15622's 3.5 m/s² ACC limit; a reference that
    jumps to the follow speed is tracked by braking hard, about 6.5 m/s² for a car 35 m
    ahead)."""
    other_max_decel: float = 12.0
    """m/s², bound on the other vehicles' deceleration estimated from two samples (ours:
    above any car's braking, 1.2 g; filters measurement jumps)."""
    other_lateral_accel: float = 3.0
    """m/s², bound on the other vehicles' lateral acceleration estimated from two samples
    (ours: a firm evasive lane change, as the ego's own; filters measurement jumps)."""
    lateral_margin: float = 0.2
    """m, a vehicle counts as in the ego's lane once its predicted side is within this of the
    ego's (ours)."""
    w_speed: float = 1.0
    """1/(m/s)², weight of speed tracking."""
    w_accel: float = 0.5
    """1/(m/s²)², weight of acceleration."""
    w_jerk: float = 0.01
    """1/(m/s³)², weight of jerk."""
    w_slack: float = 1.0e3
    """1/m, weight of the safety slack (it only matters inside its tolerance band: the
    planner learns an option's least slack exactly, see mpc.qp)."""
    w_slack_quadratic: float = 10.0
    """1/m², quadratic safety-slack weight (strict convexity)."""
    w_headway: float = 20.0
    """1/m, weight of the headway slack (ours: a metre of headway is worth about 4.5 m/s of
    speed error held for 1 s, so a cut-in inside the headway is let back gently, not
    braked away)."""
    w_headway_quadratic: float = 1.0
    """1/m², quadratic headway-slack weight (strict convexity)."""
    switch_cost: float = 500.0
    """cost units of switching between the last chosen option and another (ours: a plan to
    pass a cut-in, or to stay behind it, is kept unless the other becomes clearly better;
    switching back and forth ends alongside it)."""
    switch_margin: float = 0.3
    """m, when every option violates its margins, the last option is kept unless another
    keeps a collision margin larger by this much (ours: no dithering between braking and
    passing; with a margin as small as 0.1 m, a planner that has begun braking for a cut-in
    close ahead switches to passing it on a difference of that size in the cautious
    prediction, and then neither option is left)."""
    lane_change_cost: float = 200.0
    """cost units of choosing a lane change (ours: worth about 14 m/s of speed error over 1 s,
    so a free lane is not taken to keep a comfortable speed, only to avoid slack)."""
    slack_tolerance: float = 1.0e-3
    """m, a slack below this counts as zero (and bounds the slack of the comfort QP)."""
    feasibility_bias_band: float = 0.5
    """m, an option whose rows bound the ego from both sides is tried with hard rows when the
    feasibility QP's least slack is below this (that slack is biased upward by its faint
    comfort terms, see mpc.qp)."""
    hedge_lateral_speeds: tuple[float, ...] = (1.5, 1.0, 0.5, 0.0)
    """m/s, when every option collides under the cautious lateral prediction and no lane
    change can be started, these lower caps of the predicted lateral speed (0: the observed
    speed held) are tried in turn and the first under which an option avoids the collision
    is acted on (ours: while a lateral manoeuvre builds up its final speed is unknown;
    planning for a future in which the collision is certain gives away the futures in which
    it can be avoided.  The 0.5 rung: with 1.0 next to 0, a cut-in settling at 0.8 m/s is
    braked for on the 1.0 future, where passing looks metres short, and passing comes too
    late; on the 0.5 future passing is seen to save it)."""
    lane_change_delay_step: float = 0.1
    """s, when no option keeps the margins now, lane changes started later are tried, on
    this grid (the control step: on a coarser grid the plan "start in 0.3 s" chosen at one
    step is "start in 0.2 s" at the next, which is not on the grid, and the planner gives up
    a lane change it has been braking for), each behind the faster vehicles approaching from
    behind in the other lanes."""
    lane_change_latest_delay: float = 2.0
    """s, the latest of them (ours: letting a vehicle from behind pass and changing lane
    behind it takes the oracle 1.1 to 1.5 s on cut_in_traffic's rear-approach grid; beyond
    2 s, with the 2.76 s lane change, the 5 s horizon no longer sees it end)."""
    lane_change_ahead: bool = True
    """Whether a later lane change may also pass the slower vehicles ahead that are not in
    the ego's lane first and go in ahead of them (a slow car in the target lane), where no
    lane change behind them keeps the margins (ours: with a slow cut-in ahead and a slow car
    a few tens of metres ahead in the escape lane, neither braking nor a lane change behind
    the slow car may avoid the cut-in, where passing both and moving over in front of the
    slow car keeps tens of metres)."""
    pass_held_between_samples: bool = True
    """Whether passing a cut-in, where a lane change keeps its margins too and passing is
    the cheaper plan, must keep its margins at the samples on either side of every overlap,
    as the lane change always does, or yield to the lane change (ours: the sampled rows let a
    pass through whose overlap begins between two 0.25 s samples, a graze where the lane
    change keeps metres.  They are held only where a lane change competes: without one,
    passing may be the only way out, and the held rows, stricter than the sampled ones, give
    some of those passes up)."""
    eps: float = 1.0e-4
    """OSQP absolute and relative tolerances."""
    max_iter: int = 2000
    """OSQP iteration limit (a solve that hits it is inaccurate and is not trusted)."""
    check_termination: int = 10
    """OSQP checks convergence every this many iterations (its default 25 wastes most of
    a warm-started solve, which converges in a few)."""
    polish: bool = True
    """OSQP's polishing: an exact active-set solve after ADMM (hard rows then hold to
    round-off, not to eps)."""
    other_lateral_speed: float = 2.0
    """m/s, the lateral speed up to which an observed lateral acceleration is predicted to
    continue (ours: above the cases' 1.7 m/s and most lane changes on highways, where lateral
    speeds stay below about 1.5 m/s)."""
    maneuver: LaneChangeParams = field(default_factory=LaneChangeParams)
    """The lane change's lateral profile (the same as RBA's)."""

    @property
    def lane_change_delays(self) -> list[float]:
        """s, the start delays of the later lane changes, earliest first (0: a lane change
        started now, behind the vehicles it lets pass)."""
        n = int(self.lane_change_latest_delay / self.lane_change_delay_step + 1e-9)
        return [k * self.lane_change_delay_step for k in range(n + 1)]

    @property
    def later_lane_changes(self) -> list[tuple[float, bool]]:
        """(delay in s, whether it passes the slower vehicles ahead outside the ego's lane
        first) of every later lane change, in the order they are tried: all that go in behind
        the vehicles ahead in the target lane, earliest first, then all that pass them first.
        (Staying behind is the default; passing a slower car to move over in front of it is
        for where no lane change behind it keeps the margins.)"""
        return ([(d, False) for d in self.lane_change_delays]
                + [(d, True) for d in self.lane_change_delays if self.lane_change_ahead])

    @property
    def steps(self) -> int:
        """N, prediction steps."""
        return self.fine_steps + self.coarse_steps

    def step_lengths(self) -> list[float]:
        """s, the length of every prediction step."""
        return [self.fine_step] * self.fine_steps + [self.coarse_step] * self.coarse_steps

    def times(self) -> list[float]:
        """s, the times of the predicted samples 1..N."""
        out, t = [], 0.0
        for h in self.step_lengths():
            t += h
            out.append(t)
        return out
