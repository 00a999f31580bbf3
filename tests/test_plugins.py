"""Bring-your-own models: the example plug-ins of examples/ end to end through the CLI, from
outside the project's registries, and plug-ins that break the interface.

The example package is installed into the test environment by ``make`` (its entry points
``ACC`` and ``GapKeeper`` in the ``cutin.models`` group); everything here goes through
``verify.cli.main`` as a user's command would.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import shutil
import sys
import textwrap
from pathlib import Path

import pytest

from models.base import DirectController, FollowingDistance, ModelInfo, SafetyRule
from models.invariants import CertificationLemmas
from verify import plugins
from verify.cli import main
from verify.registry import MODELS, PLANNERS, VARIANTS

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples" / "cutin_examples"
SCENE = ["--v-ego", "100", "--v-cut", "60", "--dx0", "15", "--v-lat", "1"]
ACC_SPEC, GAP_SPEC = "cutin_examples.acc:ACC", "cutin_examples.gap_keeper:GapKeeper"
GRID = "v_ego=90,110;v_cut=50;dx0=5:25:10;v_lat=1"


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code: int, err: str) -> str:
    """The error line of a refused command (exit 2, one line, no traceback)."""
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("cutin: error: ")
    return lines[0]


def examples_digest(folder: Path = EXAMPLES) -> str:
    """The plug-in digest, computed here independently: each .py file of the package (path
    relative to the package's parent, then its size and bytes), in path order."""
    h = hashlib.sha256()
    for f in sorted(folder.rglob("*.py"), key=lambda p: p.relative_to(folder.parent).as_posix()):
        data = f.read_bytes()
        h.update(f"{f.relative_to(folder.parent).as_posix()}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def _protocol_members(protocol: type) -> set[str]:
    """The members a protocol declares, its own and its base protocols' (not object's)."""
    own = (ModelInfo, SafetyRule, DirectController, CertificationLemmas, FollowingDistance)
    return {name for cls in protocol.__mro__ if cls in own for name in vars(cls)
            if not name.startswith("_")}


@pytest.mark.parametrize("kind", list(plugins.INTERFACE))
def test_the_interface_table_is_the_protocols(kind: str) -> None:
    """verify/plugins.py's table names each protocol's members, as they are declared: its
    methods' parameters, and as required exactly the members the protocol says it needs."""
    protocol, members = plugins.INTERFACE[kind]
    assert {m.name for m in members} == _protocol_members(protocol)
    required = {"rule": {"name", "reaction", "assess"}, "controller": {"name", "decide"}}[kind]
    assert {m.name for m in members if m.required} == required
    assert f"Required: ``{'``, ``'.join(sorted(required, key=[m.name for m in members].index))}``" \
        in " ".join((protocol.__doc__ or "").split())
    for table, proto in ((members, protocol), (plugins.LEMMAS, CertificationLemmas),
                         (plugins.FOLLOWING, FollowingDistance)):
        if proto is not protocol:
            assert {m.name for m in table} == _protocol_members(proto)
        for m in table:
            declared = inspect.getattr_static(proto, m.name)
            assert m.kind == ("method" if inspect.isfunction(declared) else "property"), m
            if m.kind == "method":
                params = list(inspect.signature(declared).parameters)[1:]
                assert tuple(params) == m.args, m


def test_the_examples_implement_the_protocols() -> None:
    from cutin_examples.acc import ACC
    from cutin_examples.gap_keeper import GapKeeper

    acc, keeper = plugins.check_interface(ACC(), "ACC"), plugins.check_interface(
        GapKeeper(), "GapKeeper")
    assert isinstance(acc, SafetyRule) and not isinstance(acc, DirectController)
    assert isinstance(acc, CertificationLemmas) and not acc.direct
    assert isinstance(keeper, DirectController) and not isinstance(keeper, SafetyRule)
    assert keeper.direct and not isinstance(keeper, CertificationLemmas)


def test_the_acc_judges_a_vehicle_behind_the_ego_safe() -> None:
    """The ACC's one certification claim (``safe_when_ahead``), tested as the built-in
    rules' is: with the ego certainly ahead, certainly safe for every observation of a wide
    interval box; with the ego behind, the same box can be unsafe."""
    import dataclasses

    import numpy as np
    from cutin_examples.acc import ACC

    from models import interval as iv
    from models.base import EgoObs, TargetObs, VehicleShape
    from models.ops import INTERVAL
    from models.profile import DEFAULT

    n = 64
    rng = np.random.default_rng(7)

    def wide(a: float, b: float) -> iv.Interval:
        cut = np.sort(rng.uniform(a, b, (2, n)), axis=0)
        cut[:, 0] = a, b
        return iv.Interval(cut[0], cut[1])

    ego = EgoObs(speed=wide(0.0, 70.0), accel=wide(-10.0, 5.0), speed_error=wide(-30.0, 30.0),
                 shape=VehicleShape(), plan_speed=wide(0.0, 70.0))
    gap = wide(-1000.0, 1000.0)
    ahead = iv.BoolInterval(np.ones(n, dtype=bool), np.zeros(n, dtype=bool))
    target = TargetObs(gap=gap, centre_distance=gap + 4.3, lon_sep=wide(-10.0, 1000.0),
                       lat_gap=wide(-3.0, 10.0), speed=wide(0.0, 70.0),
                       lat_speed_toward=wide(-5.0, 5.0), ego_ahead=ahead,
                       lateral=wide(-5.0, 5.0), visible=True, shape=VehicleShape())
    model = ACC()
    assert model.safe_when_ahead
    with np.errstate(all="ignore"):
        verdict = iv.as_bool_interval(model.assess(INTERVAL, DEFAULT, ego, target).unsafe)
        assert verdict.certainly_false.all()
        behind = dataclasses.replace(target, ego_ahead=iv.BoolInterval(
            np.zeros(n, dtype=bool), np.ones(n, dtype=bool)))
        assert iv.as_bool_interval(model.assess(INTERVAL, DEFAULT, ego, behind).unsafe
                                   ).can_true.any()


def test_the_examples_are_outside_the_registries() -> None:
    for name in ("ACC", "GapKeeper"):
        assert name not in {**MODELS, **PLANNERS, **VARIANTS}
    from importlib import metadata

    names = {ep.name: ep.value for ep in metadata.entry_points(group="cutin.models")}
    assert names.get("ACC") == ACC_SPEC and names.get("GapKeeper") == GAP_SPEC


@pytest.mark.parametrize("spec,name", [(ACC_SPEC, "ACC"), ("ACC", "ACC"),
                                       (GAP_SPEC, "GapKeeper"), ("GapKeeper", "GapKeeper")])
def test_simulate_records_the_plugin(spec: str, name: str,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["simulate", "cut_in", "--model", spec, *SCENE, "--json"], capsys)
    assert code == 0, err
    prov = json.loads(out)["provenance"]
    assert prov["model"] == name
    module = {"ACC": ACC_SPEC, "GapKeeper": GAP_SPEC}[name].split(":")[0]
    assert prov["plugin"] == {"spec": spec, "module": module, "version": "0.1.0",
                              "source_sha256": examples_digest()}


def test_builtin_evidence_has_no_plugin_key(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["simulate", "cut_in", "--model", "RSS", *SCENE, "--json"], capsys)
    assert code == 0 and "plugin" not in json.loads(out)["provenance"]


def test_sweep_and_compare_with_plugins(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    from verify.api import simulate

    models = f"ACC,{GAP_SPEC},RSS"
    code, out, err = run(["sweep", "cut_in", "--values", GRID, "--model", models, "--json"],
                         capsys)
    assert code == 0, err
    data = json.loads(out)
    assert list(data["models"]) == ["ACC", GAP_SPEC, "RSS"]
    assert set(data["provenance"]["plugins"]) == {"ACC", GAP_SPEC}
    assert data["provenance"]["plugins"]["ACC"]["source_sha256"] == examples_digest()
    # The sweep's rows are the plug-in's own simulations.
    from verify.inputs import parse_values
    from verify.registry import get_case

    points = parse_values(GRID, get_case("cut_in").space).points()
    crashes = int(simulate("cut_in", GAP_SPEC, points).measures["contact"].sum())
    assert data["models"][GAP_SPEC]["crashes"] == crashes
    code, _, err = run(["compare", "cut_in", "--values", GRID, "--model", "GapKeeper,ACC",
                        "--out", str(tmp_path), "--no-plots", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(next(tmp_path.glob("*_summary.json")).read_text())
    assert set(summary["provenance"]["plugins"]) == {"GapKeeper", "ACC"}


@pytest.mark.parametrize("spec", ["ACC", GAP_SPEC])
def test_falsify_and_replay(spec: str, tmp_path: Path,
                            capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["falsify", "cut_in", "--model", spec, "--budget", "12",
                          "--out", str(tmp_path), "--json"], capsys)
    assert code == 0, err
    summary = json.loads(out)
    assert summary["falsified"]  # both collide somewhere in the cut-in box
    file = tmp_path / "counterexample.json"
    doc = json.loads(file.read_text())
    assert doc["provenance"]["plugin"]["spec"] == spec
    assert doc["provenance"]["plugin"]["source_sha256"] == examples_digest()
    # Never imported from the file: without --model the replay is refused ...
    line = one_line_error(*run(["replay", str(file)], capsys)[::2])
    assert f"--model {spec}" in line
    # ... and so it is with a spec other than the recorded one (even of the same class).
    other = "cutin_examples.acc:ACC" if spec == "ACC" else "GapKeeper"
    assert f"not {other}" in one_line_error(*run(["replay", str(file), "--model", other],
                                                 capsys)[::2])
    code, out, err = run(["replay", str(file), "--model", spec, "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["identical"]


def test_replay_refuses_a_changed_plugin_source(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["falsify", "cut_in", "--model", "ACC", "--budget", "3", "--method",
                        "random", "--out", str(tmp_path / "run"), "--json"], capsys)
    assert code == 0, err
    file = tmp_path / "run" / "counterexample.json"
    file = file if file.exists() else tmp_path / "run" / "best.json"
    # The same package, one comment added, found first on the path.
    copy = tmp_path / "site" / "cutin_examples"
    shutil.copytree(EXAMPLES, copy, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "acc.py").write_text((copy / "acc.py").read_text() + "# changed\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    for name in [m for m in sys.modules if m.split(".")[0] == "cutin_examples"]:
        monkeypatch.delitem(sys.modules, name)
    line = one_line_error(*run(["replay", str(file), "--model", "ACC"], capsys)[::2])
    assert "differs" in line and examples_digest(copy)[:12] in line
    assert sys.modules["cutin_examples.acc"].__file__ == str(copy / "acc.py")


def test_files_never_import_the_code_they_name(tmp_path: Path, data_dir: Path,
                                               monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """A file that names a module (in its model or its plug-in record) is refused before
    anything is imported; a built-in model's file takes no --model."""
    marker = tmp_path / "imported"
    (tmp_path / "plugin_named_by_a_file.py").write_text(
        f"open({str(marker)!r}, 'w').close()\nclass Evil: pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = "plugin_named_by_a_file:Evil"
    original = next(data_dir.glob("counterexamples/*.json"))
    doc = json.loads(original.read_text())
    for crafted in ({**doc, "model": spec},
                    {**doc, "model": "Evil", "provenance": {
                        **doc["provenance"], "plugin": {"spec": spec, "source_sha256": "0"}}}):
        path = tmp_path / "crafted.json"
        path.write_text(json.dumps(crafted))
        one_line_error(*run(["replay", str(path)], capsys)[::2])
        one_line_error(*run(["export-xosc", str(path)], capsys)[::2])
    assert not marker.exists() and "plugin_named_by_a_file" not in sys.modules
    assert "without --model" in one_line_error(*run(["replay", str(original), "--model",
                                                     "ACC"], capsys)[::2])


def test_certify_and_check_a_plugin(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["certify", "cut_in", "--model", "ACC", "--time-limit", "1.5",
                          "--workers", "1", "--out", str(tmp_path), "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["volume"]["safe"] > 0
    file = tmp_path / "certificate.json"
    doc = json.loads(file.read_text())
    assert doc["model"] == "ACC" and doc["plugin"]["source_sha256"] == examples_digest()
    assert "--model ACC" in one_line_error(*run(["check-certificate", str(file)], capsys)[::2])
    assert "not GapKeeper" in one_line_error(*run(["check-certificate", str(file), "--model",
                                                   "GapKeeper"], capsys)[::2])
    code, out, err = run(["check-certificate", str(file), "--model", "ACC", "--json"], capsys)
    assert code == 0, err
    assert json.loads(out)["ok"]


def test_bench_mpc_sets_plugins_beside_the_mpc(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["bench", "mpc", "--timing", "1", "--sample", "3", "--processes", "1",
                          "--sets", "jrc-low", "--models", f"ACC,{GAP_SPEC}", "--json"], capsys)
    assert code == 0, err
    rows = json.loads(out)["cases"]["jrc-low"]
    assert list(rows) == ["ACC", GAP_SPEC, "MPC"] and all(r["n"] == 3 for r in rows.values())


BROKEN = '''
from models.base import DirectController, ReactionParams, SafetyRule
from cutin_examples.acc import ACC
from cutin_examples.gap_keeper import GapKeeper


class NoAssess(SafetyRule):
    name = "NoAssess"

    @property
    def reaction(self):
        return ReactionParams(0.35, 0.0, 12.65, 7.0)


class BadProfiles(ACC):
    name = "BadProfiles"
    profiles = "default"


class ClaimsJrc(ACC):
    name = "ClaimsJrc"
    profiles = ("default", "jrc")


class BuiltinName(ACC):
    name = "RSS"


class WrongAssess(ACC):
    name = "WrongAssess"

    def assess(self, ops, ego, target):
        return None


class BadReaction(ACC):
    name = "BadReaction"

    @property
    def reaction(self):
        return 0.35


class NoDecide(DirectController):
    name = "NoDecide"


class NoName(SafetyRule):
    reaction = ReactionParams(0.35, 0.0, 12.65, 7.0)

    def assess(self, ops, profile, ego, target):
        return None


class DirectRule(ACC):
    name = "DirectRule"
    direct = True


class LemmaOnController(GapKeeper):
    name = "LemmaOnController"
    safe_when_ahead = True


class HalfLemmas(SafetyRule):
    name = "HalfLemmas"
    reaction = ReactionParams(0.35, 0.0, 12.65, 7.0)

    def assess(self, ops, profile, ego, target):
        return None

    def lateral_holds(self, lat_gap_high, toward_low=None):
        return None


class FailingProperty(ACC):
    name = "FailingProperty"

    @property
    def reaction(self):
        raise ValueError("no reaction\\ntoday")


class NotSubclassed:
    name = "NotSubclassed"
    profiles = ("default",)
    reaction = ReactionParams(0.35, 0.0, 12.65, 7.0)

    def assess(self, ops, profile, ego, target):
        return None


class NeedsArguments(ACC):
    name = "NeedsArguments"

    def __init__(self, gap):
        pass


class NumericOnly(ACC):
    name = "NumericOnly"
    numeric_only = True


NOT_A_CLASS = 42
'''

CASES_BROKEN = [
    ("NoAssess", "missing method assess(ops, profile, ego, target) (models.base.SafetyRule)"),
    ("BadProfiles", "profiles must be a non-empty tuple of profile names"),
    ("ClaimsJrc", "profiles may not name jrc"),
    ("BuiltinName", "name 'RSS' is a built-in model's name"),
    ("WrongAssess", "method assess(ops, profile, ego, target): its signature is"),
    ("BadReaction", "reaction must return models.base.ReactionParams, got float"),
    ("NoDecide", "missing method decide(ops, profile, ego, targets, memory) "
                 "(models.base.DirectController)"),
    ("NoName", "missing property name (models.base.ModelInfo)"),
    ("DirectRule", "direct is True but the model has no decide"),
    ("LemmaOnController", "property safe_when_ahead is a certification lemma of "
                          "models.invariants.CertificationLemmas, for rules only"),
    ("HalfLemmas", "missing property safe_when_ahead (subclass "
                   "models.invariants.CertificationLemmas for its default)"),
    ("FailingProperty", "property reaction raised ValueError: no reaction today"),
    ("NotSubclassed", "missing property direct (subclass models.base.SafetyRule for its "
                      "default)"),
    ("NeedsArguments", "NeedsArguments must be callable without arguments"),
    ("NOT_A_CLASS", "NOT_A_CLASS is not a class or a zero-argument factory returning a "
                    "model, but int 42"),
    ("Absent", "module broken_plugins_for_tests has no attribute Absent"),
]


@pytest.fixture
def broken(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    (tmp_path / "broken_plugins_for_tests.py").write_text(textwrap.dedent(BROKEN))
    (tmp_path / "plugin_that_fails_to_import.py").write_text("raise RuntimeError('boom')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    return "broken_plugins_for_tests"


@pytest.mark.parametrize("attr,message", CASES_BROKEN)
def test_a_broken_plugin_gets_one_line(attr: str, message: str, broken: str,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    spec = f"{broken}:{attr}"
    line = one_line_error(*run(["simulate", "cut_in", "--model", spec, *SCENE], capsys)[::2])
    assert line.startswith(f"cutin: error: --model {spec}: ") and message in line, line


@pytest.mark.parametrize("spec,message", [
    ("no_such_package_here.models:ACC", "cannot import no_such_package_here.models (No module "
                                        "named 'no_such_package_here')"),
    ("plugin_that_fails_to_import:ACC", "importing plugin_that_fails_to_import failed: "
                                        "RuntimeError: boom"),
    ("not a module:X", "expected package.module:Name"),
])
def test_a_plugin_that_cannot_be_imported_gets_one_line(spec: str, message: str, broken: str,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    line = one_line_error(*run(["sweep", "cut_in", "--values", GRID, "--model", f"RSS,{spec}"],
                               capsys)[::2])
    assert message in line, line


def test_unknown_names_and_uncertifiable_plugins(broken: str,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    line = one_line_error(*run(["simulate", "cut_in", "--model", "NoSuchModel", *SCENE],
                               capsys)[::2])
    assert "unknown model 'NoSuchModel'" in line and "ACC, GapKeeper" in line
    line = one_line_error(*run(["certify", "cut_in", "--model", f"{broken}:NumericOnly",
                                "--time-limit", "1"], capsys)[::2])
    assert "numeric_only" in line
    line = one_line_error(*run(["certify", "cut_in", "--model", "GapKeeper", "--time-limit",
                                "1"], capsys)[::2])
    assert "certification needs a rule (models.base.SafetyRule)" in line
    line = one_line_error(*run(["bench", "falsify", "--models", f"ACC,{broken}:NoAssess"],
                               capsys)[::2])
    assert "missing method assess" in line
