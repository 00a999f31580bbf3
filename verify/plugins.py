"""Models and controllers from the user's own package: ``--model package.module:Name``.

A plug-in is named on the command line, never by a file: either ``package.module:Name`` (the
module is imported and ``Name`` looked up; dotted names reach nested attributes) or the name of
an entry point in the ``cutin.models`` group of an installed distribution.  ``Name`` is a class
or a zero-argument factory; every lookup makes a fresh model (models may keep per-run state,
the MPC's telemetry for one).  Before anything runs, the model is checked member for member
against the protocol of its kind (:data:`INTERFACE`: ``models.base.SafetyRule`` or
``models.base.DirectController``, told apart as ``models.controller.Controller`` tells them,
by ``decide``), and each problem is one line of :class:`InputError` naming the missing or wrong
member.

Evidence made with a plug-in records :func:`record`: its spec, module, distribution version
and a SHA-256 of its source.  Files are resolved by ``verify.registry.model_for_file``: a file
that names code is data, and importing what it names would run whatever its author chose.

This module imports nothing of ``verify``: the one model lookup (``verify.registry``) builds on
it, and reserved names (the built-in models') are that lookup's business.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import inspect
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from cases.base import InputError
from models.base import (
    DirectController,
    FollowingDistance,
    ModelInfo,
    ReactionParams,
    SafetyModel,
    SafetyRule,
)
from models.invariants import CertificationLemmas
from models.profile import PROFILES
from verify.sources import package_sources, update

GROUP = "cutin.models"
"""The entry-point group installed distributions register their models in."""

FLAG = "--model"


# --- the interface --------------------------------------------------------------------------


def _show(value: Any) -> str:
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


def _is_bool(value: Any) -> str | None:
    return None if isinstance(value, bool) else f"must be True or False, got {_show(value)}"


def _is_name(value: Any) -> str | None:
    if isinstance(value, str) and value.strip():
        return None
    return f"must be a non-empty string, got {_show(value)}"


def _is_profiles(value: Any) -> str | None:
    if not isinstance(value, tuple) or not value or not all(isinstance(p, str) for p in value):
        return (f"must be a non-empty tuple of profile names (e.g. (\"default\",)), got "
                f"{_show(value)}")
    unknown = [p for p in value if p not in PROFILES]
    if unknown:
        return f"unknown profile {unknown[0]!r} (profiles: {', '.join(PROFILES)})"
    if "jrc" in value:
        # The jrc profile reproduces the reference implementation, which knows its four
        # models only: a plug-in's verdicts there would be attributed to the reference.
        return "may not name jrc (that profile reproduces the reference's four models only)"
    return None


def _is_reaction(value: Any) -> str | None:
    if isinstance(value, ReactionParams):
        return None
    return f"must return models.base.ReactionParams, got {_show(value)}"


def _is_names(value: Any) -> str | None:
    if isinstance(value, tuple) and all(isinstance(v, str) for v in value):
        return None
    return f"must be a tuple of strings, got {_show(value)}"


@dataclass(frozen=True)
class Member:
    """One member of a protocol, as the error messages name it."""

    name: str
    kind: str
    """"property" (an attribute does) or "method"."""
    protocol: type
    """The protocol of models.base / models.invariants that declares it."""
    required: bool = False
    """The protocol gives no default: the plug-in must define it."""
    args: tuple[str, ...] = ()
    """A method's parameters after ``self`` (its signature is bound to them)."""
    check: Callable[[Any], str | None] | None = None
    """A property's value: None if fine, else what is wrong with it."""

    def __str__(self) -> str:
        if self.kind == "method":
            return f"method {self.name}({', '.join(self.args)})"
        return f"property {self.name}"

    @property
    def where(self) -> str:
        """The protocol, as its import path."""
        return _name(self.protocol)


def _prop(name: str, protocol: type, check: Callable[[Any], str | None],
          required: bool = False) -> Member:
    return Member(name, "property", protocol, required, check=check)


def _method(name: str, protocol: type, *args: str, required: bool = False) -> Member:
    return Member(name, "method", protocol, required, args)


MODEL_INFO: tuple[Member, ...] = (
    _prop("name", ModelInfo, _is_name, required=True),
    _prop("profiles", ModelInfo, _is_profiles),
    _prop("direct", ModelInfo, _is_bool),
    _prop("numeric_only", ModelInfo, _is_bool),
    _prop("changes_lanes", ModelInfo, _is_bool),
)
RULE: tuple[Member, ...] = (
    _prop("reaction", SafetyRule, _is_reaction, required=True),
    _method("assess", SafetyRule, "ops", "profile", "ego", "target", required=True),
    _prop("diagnostics", SafetyRule, _is_names),
    _prop("stays_safe_receding", SafetyRule, _is_bool),
    _method("stops_runs", SafetyRule, "profile"),
    _method("lane_change_request", SafetyRule, "ops", "profile", "ego", "targets",
            "assessments", "lane"),
)
CONTROLLER: tuple[Member, ...] = (
    _method("decide", DirectController, "ops", "profile", "ego", "targets", "memory",
            required=True),
)
LEMMAS: tuple[Member, ...] = (
    _prop("safe_when_ahead", CertificationLemmas, _is_bool),
    _method("lateral_holds", CertificationLemmas, "lat_gap_high", "toward_low"),
    _method("reacted_invariant", CertificationLemmas, "gap", "closing_speed", "decel_low",
            "dt", "hold_left"),
    _method("cruise_invariant", CertificationLemmas, "ego_speed", "leader_speed", "dt",
            "hold_steps"),
)
FOLLOWING: tuple[Member, ...] = (
    _method("following_distance", FollowingDistance, "speed", "profile", "ops"),
)

INTERFACE: dict[str, tuple[type, tuple[Member, ...]]] = {
    # A check (is it safe?) whose unsafe verdict triggers the common reaction (latch, delay,
    # jerk-limited braking; models/controller.py), written against models/ops.py.
    "rule": (SafetyRule, (*MODEL_INFO, *RULE)),
    # Sets the acceleration itself every step: no latch and no reaction delay.
    "controller": (DirectController, (*MODEL_INFO, *CONTROLLER)),
}
"""Per kind, the protocol the simulator tells it by and every member of that protocol (tested
against the protocols' own members): the required ones the plug-in defines, the others it
inherits by subclassing the protocol or defines itself.  :data:`LEMMAS` (a rule's optional
certification lemmas) and :data:`FOLLOWING` are checked where a model has any of them."""

_PROTOCOLS = (ModelInfo, SafetyRule, DirectController, CertificationLemmas, FollowingDistance)


def _owner(model: Any, name: str) -> type | None:
    """The class whose definition of ``name`` the model uses (None: an instance attribute or
    none at all)."""
    for cls in type(model).__mro__:
        if name in vars(cls):
            return cls
    return None


def _defines(model: Any, name: str) -> bool:
    """The model (its class or a base class other than a protocol) defines ``name``."""
    if name in getattr(model, "__dict__", {}):
        return True
    owner = _owner(model, name)
    return owner is not None and owner not in _PROTOCOLS


def _problem(model: Any, member: Member) -> str | None:
    """What is wrong with a present member (None: nothing)."""
    try:
        value = getattr(model, member.name)
    except Exception as err:  # a property that fails: the plug-in's own error, on one line
        return f"{member} raised {type(err).__name__}: {_one_line(err)}"
    if member.kind == "method":
        if not callable(value):
            return f"{member} is not callable ({_show(value)})"
        try:
            signature = inspect.signature(value)
        except ValueError:  # no signature to read (a C function): trusted
            return None
        try:
            signature.bind(*member.args)
        except TypeError:
            return f"{member}: its signature is {member.name}{signature}"
        return None
    if member.check is not None:
        wrong = member.check(value)
        if wrong is not None:
            return f"{member.name} {wrong}"
    return None


def _name(protocol: type) -> str:
    return f"{protocol.__module__}.{protocol.__name__}"


_ABSENT = object()


def _check_members(model: Any, members: tuple[Member, ...], protocol: type, where: str
                   ) -> None:
    """Every member present and well-formed; ``protocol`` gives the defaults of the members
    that have one (a class inherits them by subclassing it)."""
    for m in members:
        if m.required and not _defines(model, m.name):
            raise InputError(f"{where}: missing {m} ({m.where})")
        # (looked up without running it: a property that fails is reported below)
        if inspect.getattr_static(model, m.name, _ABSENT) is _ABSENT:
            raise InputError(f"{where}: missing {m} (subclass {_name(protocol)} for its "
                             "default)")
        wrong = _problem(model, m)
        if wrong is not None:
            raise InputError(f"{where}: {wrong}")


def kind_of(model: Any) -> str:
    """"controller" for a model that decides (``decide``), else "rule": the test
    ``models.controller.Controller`` makes (isinstance of the protocol), before the members
    that make it true are checked."""
    return "controller" if callable(getattr(model, "decide", None)) else "rule"


def check_interface(model: Any, where: str) -> SafetyModel:
    """``model`` if it provides the protocol of its kind, else InputError naming the first
    missing or wrong member (``where`` starts the message)."""
    kind = kind_of(model)
    protocol, members = INTERFACE[kind]
    _check_members(model, members, protocol, where)
    direct = model.direct
    if direct != (kind == "controller"):
        raise InputError(f"{where}: direct is {direct} but the model "
                         + ("defines decide (a models.base.DirectController)" if direct is False
                            else "has no decide (a models.base.SafetyRule)"))
    lemmas = [m for m in LEMMAS if _defines(model, m.name)]
    if lemmas:
        if kind == "controller":
            raise InputError(f"{where}: {lemmas[0]} is a certification lemma of "
                             "models.invariants.CertificationLemmas, for rules only")
        _check_members(model, LEMMAS, CertificationLemmas, where)
    if any(_defines(model, m.name) for m in FOLLOWING):
        _check_members(model, FOLLOWING, FollowingDistance, where)
    # What the simulator's own test will say: every member of the protocol is present now.
    if kind == "controller":
        assert isinstance(model, DirectController)
    else:
        assert isinstance(model, SafetyRule)
    return model


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


# --- lookup ---------------------------------------------------------------------------------


def _entry_points() -> dict[str, list[metadata.EntryPoint]]:
    found: dict[str, list[metadata.EntryPoint]] = {}
    for ep in metadata.entry_points(group=GROUP):
        same = [e for e in found.get(ep.name, []) if e.value == ep.value]
        if not same:  # (a distribution seen twice on the path registers it twice)
            found.setdefault(ep.name, []).append(ep)
    return found


def entry_point_names() -> list[str]:
    """The plug-ins installed distributions register (``cutin.models``), by name."""
    return sorted(_entry_points())


def is_spec(name: str) -> bool:
    """``name`` has the form of a plug-in (``package.module:Name`` or an installed entry
    point's name); whether it loads is :func:`load`'s answer."""
    return ":" in name or name in _entry_points()


def _target(spec: str, flag: str) -> tuple[str, str]:
    """(module, attribute path) of a spec."""
    if ":" in spec:
        module, _, attr = spec.partition(":")
    else:
        eps = _entry_points().get(spec)
        if not eps:
            raise InputError(f"{flag} {spec}: no installed distribution registers it in "
                             f"{GROUP}")
        if len(eps) > 1:
            raise InputError(f"{flag} {spec}: {len(eps)} installed distributions register it "
                             f"in {GROUP} ({', '.join(e.value for e in eps)}); name one as "
                             "package.module:Name")
        module, _, attr = eps[0].value.partition(":")
        attr = attr.split("[")[0].strip()  # (an entry point may carry [extras])
        module = module.strip()
    ok = all(part.isidentifier() for part in module.split(".")) and all(
        part.isidentifier() for part in attr.split("."))
    if not ok:
        raise InputError(f"{flag} {spec}: expected package.module:Name")
    return module, attr


def _import(module: str, where: str) -> Any:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        raise InputError(f"{where}: cannot import {module} ({_one_line(err)})") from None
    except Exception as err:  # the plug-in's own failure while importing: one line
        raise InputError(f"{where}: importing {module} failed: {type(err).__name__}: "
                         f"{_one_line(err)}") from None


_MADE: dict[int, str] = {}
"""id of every model :func:`load` made (or :func:`derive` derived) → its spec; an entry leaves
with its model."""
_KEPT: list[Any] = []
"""Models that cannot be weakly referenced: kept alive, so that their id is never reused."""
_LOADED: set[str] = set()
"""Every spec :func:`load` was given in this process."""


def load(spec: str, flag: str = FLAG) -> SafetyModel:
    """A fresh model of the plug-in ``spec``, checked against the interface."""
    where = f"{flag} {spec}"
    module_name, attr = _target(spec, flag)
    obj = _import(module_name, where)
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise InputError(f"{where}: module {module_name} has no attribute {attr}")
        obj = getattr(obj, part)
    if not (isinstance(obj, type) or inspect.isfunction(obj) or inspect.ismethod(obj)):
        raise InputError(f"{where}: {attr} is not a class or a zero-argument factory "
                         f"returning a model, but {_show(obj)}")
    try:
        inspect.signature(obj).bind()
    except TypeError:
        raise InputError(f"{where}: {attr} must be callable without arguments (its "
                         f"signature is {attr}{inspect.signature(obj)})") from None
    except ValueError:
        pass
    try:
        model = obj()
    except Exception as err:
        raise InputError(f"{where}: {attr}() failed: {type(err).__name__}: "
                         f"{_one_line(err)}") from None
    checked = check_interface(model, where)
    derive(checked, spec)
    _LOADED.add(spec)
    return checked


def derive(model: Any, spec: str | None) -> None:
    """``model`` is the plug-in ``spec`` (a copy of a loaded one with other parameters, say):
    its evidence records the plug-in.  None: nothing to record."""
    if spec is None:
        return
    key = id(model)
    _MADE[key] = spec
    try:
        weakref.finalize(model, _MADE.pop, key, None)
    except TypeError:
        _KEPT.append(model)


def spec_of(model: Any) -> str | None:
    """The spec of a model :func:`load` made (None: a built-in or a model made elsewhere)."""
    return _MADE.get(id(model))


def loaded_digest() -> str:
    """The specs and source digests of every plug-in loaded in this process ("" if none):
    what a cache of results keyed by the project's source must add to cover them."""
    return ";".join(f"{spec}={record(spec)['source_sha256']}" for spec in sorted(_LOADED))


# --- provenance -------------------------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _distributions() -> Mapping[str, list[str]]:
    """Top-level package → distributions (read once: it scans every installed one)."""
    return metadata.packages_distributions()


def _version(module: Any) -> str | None:
    top = module.__name__.split(".")[0]
    for dist in _distributions().get(top, []):
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            continue
    return None


_DIGESTS: dict[tuple[Any, ...], str] = {}


def _stat(path: Path) -> tuple[int, int]:
    st = path.stat()
    return st.st_size, st.st_mtime_ns


def record(spec: str, flag: str = FLAG) -> dict[str, Any]:
    """What evidence made with the plug-in records: ``spec`` as given, the module it was
    found in, its distribution's version (None: not installed as one) and ``source_sha256``,
    the SHA-256 of its top-level package's .py files as they are on disk now (for each, in
    path order: its path relative to the package's parent, a NUL, its size, a NUL, its bytes).
    """
    module_name, _ = _target(spec, flag)
    module = _import(module_name, f"{flag} {spec}")
    files = package_sources(module)
    # Every simulation records it (a falsification makes hundreds): hashed again only when a
    # file's size or modification time changes.
    key = tuple((rel, str(path), *_stat(path)) for rel, path in files)
    if key not in _DIGESTS:
        h = hashlib.sha256()
        update(h, files)
        _DIGESTS[key] = h.hexdigest()
    return {"spec": spec, "module": module_name, "version": _version(module),
            "source_sha256": _DIGESTS[key]}


def evidence(model: Any) -> dict[str, Any]:
    """``{"plugin": record}`` for a model :func:`load` made; ``{}`` for any other, so that the
    evidence of built-in models keeps its exact keys."""
    spec = spec_of(model)
    return {} if spec is None else {"plugin": record(spec)}


def spec_in(recorded: Mapping[str, Any] | None) -> str | None:
    """The spec of a plug-in record (None: no record, a built-in model)."""
    return None if recorded is None else str(recorded["spec"])


def recorded(block: Any) -> Any:
    """The plug-in record of a file's block (its provenance; a certificate itself), or None."""
    return block.get("plugin") if isinstance(block, Mapping) else None


def check_record(recorded: Any, given: str | None, where: str) -> tuple[str, str]:
    """(spec, source digest) of a file's plug-in record, once ``given`` (the spec named on the
    command line) is that spec; InputError otherwise (nothing is imported here)."""
    if not isinstance(recorded, Mapping) or not all(
            isinstance(recorded.get(k), str) for k in ("spec", "source_sha256")):
        raise InputError(f"{where}: malformed plug-in record (expected spec and "
                         "source_sha256)")
    spec, digest = recorded["spec"], recorded["source_sha256"]
    if given is None:
        raise InputError(f"{where}: made with the plug-in {spec} (source sha256 "
                         f"{digest[:12]}...); name it with {FLAG} {spec} (code named inside "
                         "a file is never imported)")
    if given != spec:
        raise InputError(f"{where}: made with the plug-in {spec}, not {given}; name it with "
                         f"{FLAG} {spec}")
    return spec, digest


def check_digest(spec: str, digest: str, where: str) -> None:
    """InputError unless the source of the loaded plug-in ``spec`` is the recorded one."""
    now = record(spec)["source_sha256"]
    if now != digest:
        raise InputError(f"{where}: the source of plug-in {spec} differs from the one that "
                         f"made the file (sha256 {now[:12]}... here, {digest[:12]}... in the "
                         "file)")
