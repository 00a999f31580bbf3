"""The one registry of cases, models and profiles: every name given to the tool is resolved here.

Models are looked up by name in one function, :func:`model_factory`, so that every command
accepts the same names and says the same thing about an unknown one; a name that is no
built-in model's is a plug-in's (``package.module:Name`` or a ``cutin.models`` entry point,
:mod:`verify.plugins`), so every command runs plug-ins too.  The model classes live in
``models`` and the planner in ``mpc``; the names are given here, above both, because ``models``
must not import the planner that builds on it.  The cases' and profiles' tables (``CASES``,
``PROFILES``) are read from here too.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from cases import CASES, Case, InputError
from models.base import SafetyModel
from models.cc_human_driver import CCHumanDriver
from models.fsm import FSM
from models.idm import IDM
from models.ops import BACKENDS, Ops
from models.profile import PROFILES, Profile
from models.rba import RBA, RBAParams
from models.reg157 import Reg157
from models.rss import RSS
from models.ttc_rule import TTCRule
from verify import plugins

ModelFactory = Callable[[], SafetyModel]

MODELS: dict[str, ModelFactory] = {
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
    from mpc.planner import MPC  # the planner's solvers load only when it is asked for

    return MPC()


PLANNERS: dict[str, ModelFactory] = {"MPC": _mpc}
"""Optimising controllers (numeric backend only; see mpc/)."""

REFERENCE_MODELS = ("RSS", "FSM", "CC_human_driver", "Reg157")
"""The models of the JRC reference (the only ones the jrc profile knows)."""

VARIANTS: dict[str, ModelFactory] = {
    "RBA_brake": lambda: RBA(RBAParams(lane_change=False)),
}
"""Named variants, accepted wherever a model name is (not part of ``all``)."""

KNOWN_MODELS: dict[str, ModelFactory] = {**MODELS, **PLANNERS, **VARIANTS}
"""Every name a model may be given by."""


T = TypeVar("T")


def _named(table: Mapping[str, T], name: str, what: str) -> T:
    if name not in table:
        raise InputError(f"unknown {what} {name!r}; expected one of {', '.join(table)}")
    return table[name]


def model_factory(name: str, known: Mapping[str, ModelFactory] = KNOWN_MODELS) -> ModelFactory:
    """What makes the model called ``name``, among ``known`` (a command that runs only some
    models passes those) or a plug-in (loaded and checked here, so that a broken one fails
    before anything runs); an unknown name is an InputError listing the choices."""
    if name in known:
        return known[name]
    if name not in KNOWN_MODELS and plugins.is_spec(name):
        plugin_model(name)
        return functools.partial(plugin_model, name)
    installed = plugins.entry_point_names()
    raise InputError(f"unknown model {name!r}; expected one of {', '.join(known)}"
                     + (f", an installed plug-in ({', '.join(installed)})" if installed else "")
                     + " or package.module:Name")


def plugin_model(spec: str) -> SafetyModel:
    """A fresh model of the plug-in ``spec`` (see :mod:`verify.plugins`), whose name may not
    be a built-in model's: evidence names a model by its name."""
    model = plugins.load(spec)
    if model.name in KNOWN_MODELS:
        raise InputError(f"{plugins.FLAG} {spec}: name {model.name!r} is a built-in model's "
                         "name; choose another")
    return model


def with_plugins(spec: str, known: Mapping[str, ModelFactory]) -> list[str]:
    """The names of ``known`` and the plug-ins of the comma-separated ``spec`` (each one
    loaded, so a broken one fails here): the choices of a list of models."""
    names = list(known)
    for name in dict.fromkeys(s.strip() for s in spec.split(",")):
        if name and name not in names and name not in KNOWN_MODELS and plugins.is_spec(name):
            model_factory(name, known)
            names.append(name)
    return names


def model_for_file(recorded: Any, given: str | None, model: str, where: str) -> str:
    """The name to run a file (a counterexample, a certificate) with: the file's own built-in
    ``model``, or ``given`` (``--model``) when the file's plug-in record ``recorded`` names
    it and its source digest is the recorded one.  Code named inside a file is never
    imported: a name that is not a built-in's is refused unless the command line gives it."""
    if recorded is None:
        if given is not None and given != model:
            raise InputError(f"{where}: made with the built-in model {model}, not a plug-in; "
                             f"run it without {plugins.FLAG}")
        if model not in KNOWN_MODELS:
            raise InputError(f"{where}: unknown model {model!r} (a plug-in is named on the "
                             f"command line with {plugins.FLAG}, and its file records it)")
        return model
    spec, digest = plugins.check_record(recorded, given, where)
    loaded = plugin_model(spec)
    plugins.check_digest(spec, digest, where)
    if loaded.name != model:
        raise InputError(f"{where}: plug-in {spec} is model {loaded.name}, the file's is "
                         f"{model}")
    return spec


def get_model(name: str | SafetyModel, case: Case | None = None,
              profile: Profile | None = None) -> SafetyModel:
    """The model (a name or a model), checked against what ``case`` and ``profile`` run."""
    model = model_factory(name)() if isinstance(name, str) else name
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


def make_model(name: str, params: dict[str, Any] | None = None) -> SafetyModel:
    """One of the seven models, or a plug-in, with some of its parameters replaced
    (certificates record them): planners and variants are not made with other parameters."""
    made = model_factory(name, MODELS)()
    model = made
    if params:
        p = getattr(model, "params", None)
        if p is None or not dataclasses.is_dataclass(p):
            raise InputError(f"model {name} has no parameters to set")
        model = dataclasses.replace(model, params=dataclasses.replace(p, **params))  # type: ignore[type-var]
        plugins.derive(model, plugins.spec_of(made))  # (still the plug-in, for its evidence)
    return model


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


def get_case(name: str | Case) -> Case:
    return name if isinstance(name, Case) else _named(CASES, name, "case")


def get_profile(name: str | Profile) -> Profile:
    return name if isinstance(name, Profile) else _named(PROFILES, name, "profile")


def get_backend(name: str | Ops) -> Ops:
    return _named(BACKENDS, name, "backend") if isinstance(name, str) else name
