"""Where the numbers come from: the package's version, the model's parameters, the settings."""

from __future__ import annotations

import dataclasses
import sys
from importlib import metadata
from typing import Any

import numpy as np

from cases import Case
from models.base import SafetyModel
from models.profile import Profile
from verify import plugins


def package_version() -> str:
    try:
        return metadata.version("cutin-verifier")
    except metadata.PackageNotFoundError:  # running from a source tree
        return "0+unknown"


def model_params(model: SafetyModel) -> dict[str, Any]:
    """The model's parameters as plain data ({} for a model without a parameter dataclass)."""
    p = getattr(model, "params", None)
    if p is None or not dataclasses.is_dataclass(p) or isinstance(p, type):
        return {}
    return dataclasses.asdict(p)


def provenance(case: Case, model: SafetyModel, profile: Profile, freq: float,
               n_steps: int | None, **extra: Any) -> dict[str, Any]:
    """Where a run's numbers come from; a plug-in adds its record under ``plugin`` (spec,
    module, version, source digest), a built-in model nothing, so its keys stay as they are."""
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
        **plugins.evidence(model),
        **extra,
    }
