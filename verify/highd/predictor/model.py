"""The learned predictor: LightGBM models per horizon, trained, applied, saved and loaded.

Per horizon h (``labels.HORIZONS``):

- ``cut_h``: a binary classifier, P(C cuts in ahead of F within h), on every sample;
- ``finite_h``: a binary classifier, P(the TTC at h is finite), on the samples whose TTC at h
  is known;
- ``ttc_h``: a least-squares regressor of the TTC at h, on the samples where it is finite;
- ``ttc_lo_h``, ``ttc_hi_h``: quantile regressors at ``QUANTILES`` (16% and 84%: ± one
  standard deviation of a normal), the spread that feeds the Gaussian TTC risk
  (:mod:`verify.highd.predictor.risk`).

The file is one JSON object holding each model in LightGBM's own text format
(``Booster.model_to_string``), which loading parses as numbers and cannot turn into code,
unlike a pickle.  Loading checks the whole file before LightGBM sees any of it: its size, every
key and type, the digest format, each model's sha256 (a truncated or edited model text is
refused by name), and that each model's feature names are the code's :data:`FEATURES`; only
then are the Boosters built, and LightGBM's own refusal of a text is one line too.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from cases.errors import InputError
from verify.highd.predictor.features import FEATURES, STEP, WINDOW, Samples
from verify.highd.predictor.labels import TTC_CAP, Targets
from verify.inputs import load_json_object, shown
from verify.limits import MAX_PREDICTOR_BYTES, MAX_PREDICTOR_SAMPLES
from verify.report.files import atomic_path

F64 = npt.NDArray[np.float64]

FORMAT = "cutin-predictor"
VERSION = 1

QUANTILES = (0.16, 0.84)
"""The quantiles of the TTC's spread: a normal's mean ∓ one standard deviation."""

KINDS = ("cut", "finite", "ttc", "ttc_lo", "ttc_hi")
"""The models of each horizon."""

PARAMETERS: dict[str, float | int | str | bool] = {
    "learning_rate": 0.05,
    "num_leaves": 15,
    "min_data_in_leaf": 40,
    "feature_fraction": 0.9,
    "lambda_l2": 1.0,
    "num_boost_round": 200,
    # one thread and the deterministic mode: the same data and seed give the same models, bit
    # for bit (the machine's two cores are shared; the models train in seconds anyway)
    "num_threads": 1,
    "deterministic": True,
    "force_row_wise": True,
}
"""The hyper-parameters (LightGBM's names; ``num_boost_round`` is train()'s)."""

MIN_CLASS = 5
"""Samples of each class a classifier needs (fewer: nothing to learn, an error)."""

HEX64 = re.compile(r"[0-9a-f]{64}")


def model_name(kind: str, horizon: float) -> str:
    return f"{kind}_{horizon:g}"


@dataclass(frozen=True)
class Prediction:
    """(samples, horizons) arrays."""

    p_cut: F64
    p_finite: F64
    ttc: F64
    """s, the TTC's mean if finite."""
    ttc_lo: F64
    """s, its 16% quantile (at most ``ttc``)."""
    ttc_hi: F64
    """s, its 84% quantile (at least ``ttc``)."""


@dataclass(frozen=True)
class Predictor:
    horizons: tuple[float, ...]
    models: dict[str, Any]
    """model_name(kind, h) → lightgbm.Booster."""
    parameters: dict[str, Any]
    training: dict[str, Any]
    """The training data's description: recordings with their sha256, samples, the digest of
    the feature matrix and targets, the seed."""
    versions: dict[str, str] = field(default_factory=dict)

    def predict(self, s: Samples) -> Prediction:
        if not s.size:  # (LightGBM refuses an empty matrix)
            empty = np.zeros((0, len(self.horizons)))
            return Prediction(empty, empty, empty, empty, empty)
        out: dict[str, list[F64]] = {k: [] for k in KINDS}
        for h in self.horizons:
            for k in KINDS:
                out[k].append(np.asarray(self.models[model_name(k, h)].predict(s.X)))
        ttc, lo, hi = (np.stack(out[k], axis=1) for k in ("ttc", "ttc_lo", "ttc_hi"))
        # Quantile regressors are fitted apart and may cross the mean; sorted, the spread
        # stays an interval around it, and a TTC is never below one frame's worth.
        floor = 0.04
        ttc = np.clip(ttc, floor, TTC_CAP)
        lo = np.clip(np.minimum(lo, ttc), floor, TTC_CAP)
        hi = np.clip(np.maximum(hi, ttc), floor, TTC_CAP)
        return Prediction(np.stack(out["cut"], axis=1), np.stack(out["finite"], axis=1),
                          ttc, lo, hi)


def data_digest(s: Samples, y: Targets) -> str:
    """sha256 of the feature matrix and the targets (float64 and bool, C order)."""
    h = hashlib.sha256()
    for a in (s.X, y.cut, y.ttc, y.time_to_crossing):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def train(s: Samples, y: Targets, seed: int, training: Mapping[str, Any],
          progress: Callable[[str], None] | None = None,
          parameters: Mapping[str, Any] | None = None) -> Predictor:
    """The models of every horizon, trained on ``s`` with targets ``y`` (module docstring);
    ``training`` (the recordings and their digests) is recorded in the file as given;
    ``parameters`` replace some of :data:`PARAMETERS` (the tests train smaller models)."""
    import lightgbm as lgb

    if s.size > MAX_PREDICTOR_SAMPLES:
        raise InputError(f"{s.size:,} training samples: the limit is "
                         f"{MAX_PREDICTOR_SAMPLES:,}")
    chosen: dict[str, Any] = {**PARAMETERS, **(parameters or {})}
    params = {k: v for k, v in chosen.items() if k != "num_boost_round"}
    params.update(seed=seed, verbose=-1)
    rounds = int(chosen["num_boost_round"])
    models: dict[str, Any] = {}
    for i, h in enumerate(y.horizons):
        cut = y.cut[:, i]
        known = ~np.isnan(y.ttc[:, i])
        finite = np.isfinite(y.ttc[:, i])
        _enough(cut, f"cut-ins within {h:g} s")
        _enough(finite[known], f"finite TTCs at {h:g} s")
        jobs: list[tuple[str, dict[str, Any], npt.NDArray[np.bool_], Any]] = [
            ("cut", {"objective": "binary"}, np.ones(s.size, dtype=bool), cut),
            ("finite", {"objective": "binary"}, known, finite),
            ("ttc", {"objective": "regression"}, finite, y.ttc[:, i]),
            ("ttc_lo", {"objective": "quantile", "alpha": QUANTILES[0]}, finite,
             y.ttc[:, i]),
            ("ttc_hi", {"objective": "quantile", "alpha": QUANTILES[1]}, finite,
             y.ttc[:, i])]
        for kind, objective, rows, label in jobs:
            if progress:
                progress(f"training {model_name(kind, h)} on {int(rows.sum()):,} samples")
            data = lgb.Dataset(s.X[rows], label=np.asarray(label[rows], dtype=np.float64),
                               feature_name=list(FEATURES), params={"verbose": -1})
            models[model_name(kind, h)] = lgb.train({**params, **objective}, data,
                                                    num_boost_round=rounds)
    info = {**training, "samples": s.size, "seed": seed, "data_sha256": data_digest(s, y)}
    return Predictor(tuple(y.horizons), models, chosen, info, versions())


def _enough(label: npt.NDArray[np.bool_], what: str) -> None:
    pos = int(label.sum())
    if pos < MIN_CLASS or label.size - pos < MIN_CLASS:
        raise InputError(f"the training recordings hold {pos:,} {what} of {label.size:,} "
                         f"samples: too few of one class to learn from (at least {MIN_CLASS} "
                         "of each)")


def versions() -> dict[str, str]:
    out = {}
    for name in ("cutin-verifier", "lightgbm", "numpy", "scipy"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:  # pragma: no cover - run from a source tree
            out[name] = "unknown"
    return out


# -- the file --------------------------------------------------------------------------------

def to_json(p: Predictor) -> dict[str, Any]:
    texts = {name: b.model_to_string() for name, b in p.models.items()}
    return {
        "format": FORMAT, "version": VERSION,
        "horizons": list(p.horizons), "features": list(FEATURES),
        "ttc_cap": TTC_CAP, "step": STEP, "window": WINDOW, "quantiles": list(QUANTILES),
        "parameters": p.parameters, "training": p.training, "versions": p.versions,
        "models": {name: {"sha256": hashlib.sha256(text.encode()).hexdigest(), "text": text}
                   for name, text in texts.items()},
    }


def save(p: Predictor, path: Path) -> None:
    """Writes the model file atomically (an interrupted write leaves the old one whole)."""
    text = json.dumps(to_json(p), indent=1, sort_keys=True)
    if len(text) > MAX_PREDICTOR_BYTES:
        raise InputError(f"{shown(path)}: the model is {len(text):,} bytes, more than the "
                         f"limit of {MAX_PREDICTOR_BYTES:,}")
    with atomic_path(path) as tmp:
        tmp.write_text(text + "\n", encoding="utf-8")


def load(path: str | Path) -> Predictor:
    """A saved predictor, checked in full first (module docstring); InputError (one line)
    naming the file and the culprit."""
    where = shown(path)
    raw = load_json_object(path, MAX_PREDICTOR_BYTES)
    checked = check_file(raw, where)
    return _boosters(checked, where)


_KEYS = {"format", "version", "horizons", "features", "ttc_cap", "step", "window",
         "quantiles", "parameters", "training", "versions", "models"}


def check_file(raw: dict[str, Any], where: str) -> dict[str, Any]:
    """``raw`` if it is a predictor file this code can use; InputError otherwise."""
    def fail(why: str) -> InputError:
        return InputError(f"{where}: {why}")

    if set(raw) != _KEYS:
        missing, extra = sorted(_KEYS - set(raw)), sorted(set(raw) - _KEYS)
        raise fail(f"not a predictor file (missing keys {missing}, unknown keys {extra})")
    if raw["format"] != FORMAT or raw["version"] != VERSION:
        raise fail(f"format {raw['format']!r} version {raw['version']!r}, expected "
                   f"{FORMAT!r} version {VERSION}")
    if raw["features"] != list(FEATURES):
        raise fail("its features are not this code's (a model of another version's "
                   "features cannot be applied)")
    for key, value in (("ttc_cap", TTC_CAP), ("step", STEP), ("window", WINDOW),
                       ("quantiles", list(QUANTILES))):
        if raw[key] != value:
            raise fail(f"'{key}' is {raw[key]!r}, this code's is {value!r}")
    horizons = raw["horizons"]
    if (not isinstance(horizons, list) or not 1 <= len(horizons) <= 10
            or not all(_number(h) and 0 < h <= TTC_CAP for h in horizons)
            or len(set(horizons)) != len(horizons)):
        raise fail("'horizons' must be 1 to 10 distinct numbers of seconds in (0, 10]")
    for key in ("parameters", "training", "versions"):
        if not isinstance(raw[key], dict):
            raise fail(f"'{key}' is not an object")
    _check_training(raw["training"], fail)
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in raw["versions"].items()):
        raise fail("'versions' must map names to version strings")
    models = raw["models"]
    wanted = {model_name(k, h) for h in horizons for k in KINDS}
    if not isinstance(models, dict) or set(models) != wanted:
        raise fail(f"'models' must hold exactly {sorted(wanted)}")
    names_line = "feature_names=" + " ".join(FEATURES)
    for name in sorted(models):
        m = models[name]
        if (not isinstance(m, dict) or set(m) != {"sha256", "text"}
                or not isinstance(m["text"], str) or not isinstance(m["sha256"], str)
                or not HEX64.fullmatch(m["sha256"])):
            raise fail(f"model {name!r} must be {{'sha256': 64 hex digits, 'text': ...}}")
        if hashlib.sha256(m["text"].encode()).hexdigest() != m["sha256"]:
            raise fail(f"model {name!r}: its text does not match its sha256 (truncated or "
                       "edited)")
        if not m["text"].startswith("tree\n") or names_line not in m["text"].splitlines():
            raise fail(f"model {name!r}: not a LightGBM text model of this code's features")
    return raw


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)


def _check_training(t: dict[str, Any], fail: Callable[[str], InputError]) -> None:
    recs = t.get("recordings")
    if not isinstance(recs, list) or not recs or not all(
            isinstance(r, dict) and set(r) == {"recording", "sha256"}
            and isinstance(r["recording"], int) and not isinstance(r["recording"], bool)
            and 1 <= r["recording"] <= 99 and isinstance(r["sha256"], str)
            and HEX64.fullmatch(r["sha256"]) for r in recs):
        raise fail("'training.recordings' must list {'recording': 1-99, 'sha256': 64 hex "
                   "digits}")
    digest = t.get("data_sha256")
    if not isinstance(digest, str) or not HEX64.fullmatch(digest):
        raise fail("'training.data_sha256' must be 64 hex digits")


def _boosters(raw: dict[str, Any], where: str) -> Predictor:
    import lightgbm as lgb

    models = {}
    for name, m in raw["models"].items():
        try:
            booster = lgb.Booster(model_str=m["text"])
        except lgb.basic.LightGBMError as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else "refused"
            raise InputError(f"{where}: model {name!r}: LightGBM refuses it ({first})") from None
        if booster.feature_name() != list(FEATURES):
            raise InputError(f"{where}: model {name!r}: its features are not this code's")
        models[name] = booster
    return Predictor(tuple(float(h) for h in raw["horizons"]), models, raw["parameters"],
                     raw["training"], raw["versions"])

