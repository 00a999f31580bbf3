"""What users run from Python: simulate concrete scenarios, sweep grids, with provenance.

Parameters are given in the units of the case's parameter space (km/h for speeds, g for the
leader's deceleration, m, m/s) and converted to SI once, here.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import numpy as np

from cases import CASES, Case, InputError
from models import MODELS, PLANNERS, REFERENCE_MODELS, VARIANTS, SafetyModel
from models.controller import Controller
from models.ops import BACKENDS, NUMPY, Ops
from models.profile import PROFILES, Profile
from models.simulate import Trace, run_world, steps_for

CHUNK = 50_000
"""Scenarios per batch in long sweeps: bounds memory (no time × scenario arrays) and keeps
the arrays cache-friendly."""


REFERENCE_CHUNK = 10_000

PLANNER_CHUNK = 2_000
"""Scenarios per batch for planners (the MPC keeps warm starts per scenario and option)."""


def package_version() -> str:
    try:
        return metadata.version("cutin-verifier")
    except metadata.PackageNotFoundError:  # running from a source tree
        return "0+unknown"


def get_case(name: str | Case) -> Case:
    if isinstance(name, Case):
        return name
    if name not in CASES:
        raise InputError(f"unknown case {name!r}; expected one of {', '.join(CASES)}")
    return CASES[name]


def get_model(name: str | SafetyModel, case: Case | None = None,
              profile: Profile | None = None) -> SafetyModel:
    if isinstance(name, SafetyModel):
        model = name
    else:
        known = {**MODELS, **PLANNERS, **VARIANTS}
        if name not in known:
            raise InputError(f"unknown model {name!r}; expected one of {', '.join(known)}")
        model = known[name]()
    if case is not None and case.supported_models is not None \
            and model.name not in case.supported_models:
        raise InputError(
            f"model {model.name} is not run in case {case.name} "
            f"(supported: {', '.join(case.supported_models)})"
        )
    if profile is not None and profile.name not in model.profiles:
        raise InputError(f"model {model.name} has no {profile.name} profile (the reference "
                         f"implementation knows {', '.join(REFERENCE_MODELS)})")
    return model


def get_profile(name: str | Profile) -> Profile:
    if isinstance(name, Profile):
        return name
    if name not in PROFILES:
        raise InputError(f"unknown profile {name!r}; expected one of {', '.join(PROFILES)}")
    return PROFILES[name]


def model_names(spec: str, case: Case, profile: Profile | None = None) -> list[str]:
    """``all`` (every model the case and the profile run) or a comma-separated list."""
    if spec == "all":
        names = [m for m in MODELS
                 if case.supported_models is None or m in case.supported_models]
        if profile is not None:
            names = [m for m in names if profile.name in MODELS[m]().profiles]
        return names
    names = [s.strip() for s in spec.split(",")]
    if not all(names):
        raise InputError(f"--model {spec!r}: empty model name in the list")
    for n in names:
        get_model(n, case, profile)
    return names


@dataclass
class SimResult:
    """Measures per scenario (arrays), the trace if asked, and where the numbers come from."""

    measures: dict[str, np.ndarray]
    params: dict[str, np.ndarray]
    trace: Trace | None
    provenance: dict[str, Any] = field(default_factory=dict)

    def row(self, i: int = 0) -> dict[str, Any]:
        return {k: _scalar(v[i]) for k, v in self.measures.items()}


def _scalar(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    return x


def model_params(model: SafetyModel) -> dict[str, Any]:
    """The model's parameters as plain data ({} for a model without a parameter dataclass)."""
    p = getattr(model, "params", None)
    if p is None or not dataclasses.is_dataclass(p) or isinstance(p, type):
        return {}
    return dataclasses.asdict(p)


def provenance(case: Case, model: SafetyModel, profile: Profile, freq: float,
               n_steps: int | None, **extra: Any) -> dict[str, Any]:
    return {
        "package": "cutin-verifier",
        "version": package_version(),
        "case": case.name,
        "model": model.name,
        "model_params": model_params(model),
        "profile": profile.name,
        "dt": 1.0 / freq,
        "steps": n_steps,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        **extra,
    }


def simulate(
    case: str | Case,
    model: str | SafetyModel,
    params: Mapping[str, Any],
    *,
    profile: str | Profile = "default",
    backend: str | Ops = "numpy",
    freq: float = 10.0,
    horizon: float | None = None,
    trace: bool = False,
    retire: bool = True,
    chunk: int = CHUNK,
    progress: Callable[[int, int], None] | None = None,
) -> SimResult:
    """Closed-loop simulation of concrete scenarios (arrays of equal length, display units).

    ``freq``: control and sample rate (Hz; the ``jrc`` profile runs at the reference's 10 Hz).
    ``horizon``: simulated time in s for the ``default`` profile (the case's default if None).
    """
    c = get_case(case)
    prof = get_profile(profile)
    m = get_model(model, c, prof)
    if isinstance(backend, str):
        if backend not in BACKENDS:
            raise InputError(f"unknown backend {backend!r}; expected one of "
                             f"{', '.join(BACKENDS)}")
        ops = BACKENDS[backend]
    else:
        ops = backend
    if not (np.isfinite(freq) and freq > 0):
        raise InputError(f"freq: {freq!r} Hz must be a positive number")
    if prof.world == "reference" and freq != 10.0:
        raise InputError("the jrc profile runs at the reference's 10 Hz (dt = 0.1 s)")
    if horizon is not None and not (np.isfinite(horizon) and horizon > 0):
        raise InputError(f"horizon: {horizon!r} s must be a positive number")
    display = c.space.validate(params)
    n = next(iter(display.values())).shape[0]
    n_steps = None if prof.world == "reference" else steps_for(horizon or c.horizon, freq)
    if ops is not NUMPY and prof.world == "reference":
        raise InputError("the jrc profile runs with the numpy backend only")
    if ops is not NUMPY and m.numeric_only:
        raise InputError(f"model {m.name} runs with the numpy backend only")
    controller = Controller(m, prof, freq)
    parts: list[dict[str, np.ndarray]] = []
    traces: list[Trace] = []
    step = n if (trace or ops is not NUMPY) else max(1, chunk)
    if m.numeric_only:
        step = min(step, PLANNER_CHUNK)
    if prof.world == "reference":
        # The reference's profiles are tables per distinct parameter value: bounded chunks
        # keep them small when the values are continuous (random points in a box).
        step = min(step, REFERENCE_CHUNK)
    for start in range(0, n, step):
        sel = slice(start, min(n, start + step))
        disp = {k: v[sel] for k, v in display.items()}
        theta = c.space.to_si(disp)
        world = c.build(ops, prof, m, theta, disp, freq, n_steps or 0)
        measures, tr = run_world(world, controller, prof, ops=ops, record=trace, retire=retire)
        parts.append(measures)
        if tr is not None:
            traces.append(tr)
        if progress is not None:
            progress(sel.stop, n)
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    prov = provenance(c, m, prof, freq, n_steps, backend=getattr(ops, "name", str(ops)))
    return SimResult(measures=merged, params=display, trace=traces[0] if traces else None,
                     provenance=prov)


TTC_SUMMARY_CAP = 10.0
"""s, cap of the default profile's TTC statistics: beyond 10 s a TTC says nothing about risk,
and near-zero closing speeds (TTC → ∞) would otherwise dominate a mean."""


def headline_ttc(measures: Mapping[str, np.ndarray], profile: Profile) -> np.ndarray:
    """The TTC a sweep summarises: the reference's capped 2-D TTC in ``jrc``, the 1-D TTC to
    vehicles in the ego's path, capped at 10 s (never closing counts as 10 s), in ``default``."""
    if profile.ttc2d_capped:
        return np.asarray(measures["min_ttc_2d"])
    return np.minimum(np.asarray(measures["min_ttc"], dtype=np.float64), TTC_SUMMARY_CAP)


HARSH_BRAKING = 4.0
"""m/s², deceleration above which braking counts as harsh (the comparison's threshold)."""


def summarize(measures: Mapping[str, np.ndarray], profile: Profile) -> dict[str, Any]:
    """n, crashes, crash %, minimum-TTC mean and standard deviation (of :func:`headline_ttc`),
    share of scenarios braking harder than 4 m/s², the largest jerk, lane changes made and
    crashes a lane change caused."""
    contact = np.asarray(measures["contact"], dtype=bool)
    n = int(contact.shape[0])
    ttc = np.asarray(headline_ttc(measures, profile), dtype=np.float64)
    finite = ttc[np.isfinite(ttc)]
    decel = np.asarray(measures["max_deceleration"])
    jerk = np.asarray(measures["max_jerk"])
    return {
        "n": n,
        "crashes": int(contact.sum()),
        "crash_pct": 100.0 * float(contact.sum()) / n if n else 0.0,
        "min_ttc_mean": float(finite.mean()) if finite.size else None,
        "min_ttc_std": float(finite.std()) if finite.size else None,
        "min_ttc_finite": int(finite.size),
        "harsh_braking_share": float(np.mean(decel > HARSH_BRAKING)) if n else 0.0,
        "max_jerk": float(jerk.max()) if n else 0.0,
        "mean_max_jerk": float(jerk.mean()) if n else 0.0,
        "lane_changes": int(np.sum(measures["lane_change"])),
        "lane_change_crashes": int(np.sum(measures["lane_change_crash"])),
        **_avoidable(measures, contact),
    }


def _avoidable(measures: Mapping[str, np.ndarray], contact: np.ndarray) -> dict[str, Any]:
    if "oracle_margin" not in measures:
        return {}
    margin = np.asarray(measures["oracle_margin"])
    out = {
        "avoidable_scenarios": int(np.sum(margin >= 0)),
        "avoidable_crashes": int(np.sum(contact & (margin >= 0))),
        "avoidable_crashes_margin_0_5": int(np.sum(contact & (margin >= 0.5))),
    }
    if "oracle_margin_causal" in measures:
        causal = np.asarray(measures["oracle_margin_causal"])
        out["causal_avoidable_crashes_margin_0_5"] = int(np.sum(contact & (causal >= 0.5)))
    return out


@dataclass
class SweepResult:
    case: str
    grid: str
    profile: str
    params: dict[str, np.ndarray]
    measures: dict[str, dict[str, np.ndarray]]
    """Per model: measure arrays aligned with ``params``."""
    summary: dict[str, dict[str, Any]]
    seconds: dict[str, float]
    provenance: dict[str, Any]


def sweep(
    case: str | Case,
    points: Mapping[str, Any],
    models: list[str],
    *,
    grid_name: str = "custom",
    profile: str | Profile = "default",
    freq: float = 10.0,
    horizon: float | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    oracle: bool = True,
) -> SweepResult:
    """Every model on the same points.  In the ``default`` profile each scenario also gets the
    avoidability oracle's margin (mpc.oracle: the best any admissible control could keep), and
    each model's summary the crashes in avoidable scenarios (margin >= 0 and >= 0.5 m) and in
    scenarios the CC human-driver model avoids (R157's "preventable")."""
    c = get_case(case)
    prof = get_profile(profile)
    display = c.space.validate(points)
    measures, summary, seconds = {}, {}, {}
    prov: dict[str, Any] = {}
    model_params: dict[str, Any] = {}
    oracles: dict[str, dict[str, np.ndarray]] = {}
    with_oracle = oracle and prof.world == "exact"
    cc_contact = None
    if with_oracle and (c.supported_models is None or "CC_human_driver" in c.supported_models) \
            and "CC_human_driver" not in models:
        cc_contact = simulate(c, "CC_human_driver", display, profile=prof, freq=freq,
                              horizon=horizon).measures["contact"]
    for name in models:
        t0 = time.perf_counter()

        def report(done: int, total: int, _name: str = name) -> None:
            if progress is not None:
                progress(_name, done, total)

        res = simulate(c, name, display, profile=prof, freq=freq, horizon=horizon,
                       progress=report)
        seconds[name] = time.perf_counter() - t0
        measures[name] = res.measures
        if with_oracle:
            key = name if c.start_depends_on_model else ""
            if key not in oracles:
                oracles[key] = oracle_columns(c, name, display, prof, freq, horizon)
            res.measures.update(oracles[key])
        if name == "CC_human_driver":
            cc_contact = res.measures["contact"]
        summary[name] = summarize(res.measures, prof)
        prov = {k: v for k, v in res.provenance.items() if k not in ("model", "model_params")}
        model_params[name] = res.provenance["model_params"]
    if with_oracle and cc_contact is not None:
        add_cc_avoided(summary, measures, cc_contact)
    prov["grid"] = grid_name
    prov["models"] = model_params
    if with_oracle:
        from mpc.oracle import OracleParams

        prov["oracle"] = dataclasses.asdict(OracleParams())
        prov["oracle_causal_blind_time"] = 1.0 / freq
    return SweepResult(c.name, grid_name, prof.name, display, measures, summary, seconds, prov)


def add_cc_avoided(summary: dict[str, dict[str, Any]], measures: Mapping[str, Any],
                   cc_contact: np.ndarray) -> None:
    """Per model, ``cc_avoided_crashes``: its crashes in scenarios the CC human-driver model
    avoids (R157's "preventable" collisions)."""
    for name, m in measures.items():
        contact = np.asarray(m["contact"], dtype=bool)
        summary[name]["cc_avoided_crashes"] = int(np.sum(contact & ~np.asarray(cc_contact)))


def oracle_columns(case: Case, model: str, display: Mapping[str, np.ndarray], profile: Profile,
                   freq: float, horizon: float | None) -> dict[str, np.ndarray]:
    """Per scenario, the avoidability oracle's columns (default-profile world, mpc.oracle):
    ``oracle_margin`` (m, the best margin any admissible control keeps; the physical limit),
    ``oracle_avoidable`` (margin >= 0), ``oracle_keep_margin`` (m, the best without a lane
    change) and ``oracle_margin_causal`` (m, the same for a controller that sees the scene one
    control step late: what a controller that does not act before a cut-in moves can at best
    do; one that brakes for every slower car in the next lane can do more, see
    mpc.causal_limit)."""
    from mpc.oracle import OracleParams, oracle

    m = get_model(model, case, profile)
    n_steps = steps_for(horizon or case.horizon, freq)
    causal = OracleParams(blind_time=1.0 / freq)
    parts: dict[str, list[np.ndarray]] = {"oracle_margin": [], "oracle_keep_margin": [],
                                          "oracle_margin_causal": []}
    n = next(iter(display.values())).shape[0]
    for start in range(0, n, CHUNK):
        disp = {k: v[start:start + CHUNK] for k, v in display.items()}
        world = case.build(NUMPY, profile, m, case.space.to_si(disp), disp, freq, n_steps)
        best = oracle(world)
        parts["oracle_margin"].append(best.margin)
        parts["oracle_keep_margin"].append(best.keep_margin)
        parts["oracle_margin_causal"].append(oracle(world, causal).margin)
    out = {k: np.concatenate(v) for k, v in parts.items()}
    out["oracle_avoidable"] = out["oracle_margin"] >= 0
    return out
