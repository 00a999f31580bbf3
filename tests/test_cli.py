"""The command line: JSON contracts, outputs, and bad input (one line, exit 2, no files)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from verify.cli import main

SIM = ["simulate", "cut_in", "--model", "RSS", "--v-ego", "90", "--v-cut", "40", "--dx0", "21",
       "--v-lat", "1.0"]


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_json_contract(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run([*SIM, "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    for key in ("contact", "contact_time", "crash_type", "impact_speed", "min_gap", "min_ttc",
                "max_deceleration"):
        assert key in data
    assert data["contact"] is True and data["crash_type"] == 2 and data["min_gap"] < 0
    assert data["provenance"]["profile"] == "default"


def test_simulate_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "trace.png"
    code, out, _ = run([*SIM, "--plot", str(png)], capsys)
    assert code == 0 and "CONTACT" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sweep_json_contract_and_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["sweep", "cut_in", "--grid", "jrc-low", "--model", "RSS,Reg157",
                        "--profile", "jrc", "--out", str(tmp_path), "--format", "csv", "--json"],
                       capsys)
    assert code == 0
    data = json.loads(out)
    assert (data["case"], data["grid"], data["profile"]) == ("cut_in", "jrc-low", "jrc")
    rss = data["models"]["RSS"]
    assert {"n", "crashes", "crash_pct", "min_ttc_mean", "min_ttc_std"} <= set(rss)
    assert rss["n"] == 15930 and rss["crashes"] == 880  # the reference's count
    rows = Path(data["files"]["rows"]).read_text().splitlines()
    assert len(rows) == 1 + 2 * 15930
    assert Path(data["files"]["crash_map_RSS"]).stat().st_size > 10_000


def test_sweep_user_grid_inline_and_toml(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["sweep", "cut_in", "--values",
                        "v_ego=90;v_cut=40;dx0=1:41:20;v_lat=0.5,1.0", "--model", "FSM",
                        "--json"], capsys)
    assert code == 0 and json.loads(out)["models"]["FSM"]["n"] == 6
    toml = tmp_path / "grid.toml"
    toml.write_text('[grid]\nname = "mine"\nv_ego = [70, 90]\nv_cut = 40\n'
                    'dx0 = { start = 1, stop = 21, step = 10 }\nv_lat = [1.0]\n')
    code, out, _ = run(["sweep", "cut_in", "--grid-file", str(toml), "--model", "RSS",
                        "--json"], capsys)
    data = json.loads(out)
    assert code == 0 and data["grid"] == "mine" and data["models"]["RSS"]["n"] == 6


def test_sweep_box_samples(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["sweep", "cut_in", "--box", "v_ego=70:130,v_lat=0.5:1.5", "--samples",
                        "64", "--seed", "3", "--model", "CC_human_driver", "--json"], capsys)
    assert code == 0 and json.loads(out)["models"]["CC_human_driver"]["n"] == 64


BAD = [
    (["simulate", "cut_inn", "--model", "RSS"], "cut_inn"),
    (["simulate", "cut_in", "--model", "XYZ", "--v-ego", "90", "--v-cut", "40", "--dx0", "21",
      "--v-lat", "1"], "XYZ"),
    ([*SIM, "--profile", "fast"], "fast"),
    (["simulate", "cut_in", "--model", "RSS", "--v-ego", "90", "--v-cut", "40", "--dx0", "21"],
     "--v-lat"),
    (["simulate", "cut_in", "--model", "RSS", "--v-ego", "abc", "--v-cut", "40", "--dx0", "21",
      "--v-lat", "1"], "abc"),
    (["simulate", "cut_in", "--model", "RSS", "--v-ego", "nan", "--v-cut", "40", "--dx0", "21",
      "--v-lat", "1"], "v_ego"),
    (["simulate", "cut_in", "--model", "RSS", "--v-ego", "90", "--v-cut", "inf", "--dx0", "21",
      "--v-lat", "1"], "v_cut"),
    (["simulate", "cut_in", "--model", "RSS", "--v-ego", "-5", "--v-cut", "40", "--dx0", "21",
      "--v-lat", "1"], "v_ego"),
    (["simulate", "cut_in", "--model", "RSS", "--v-ego", "90", "--v-cut", "40", "--dx0", "-1",
      "--v-lat", "1"], "dx0"),
    (["simulate", "cut_in", "--model", "RSS", "--v-ego", "90", "--v-cut", "40", "--dx0", "21",
      "--v-lat", "7"], "v_lat"),
    (["simulate", "car_following", "--model", "Reg157", "--v-ego", "90", "--decel", "0.5"],
     "Reg157"),
    (["simulate", "cut_in", "--model", "RSS", "--v-ego", "90", "--v-cut", "40", "--dx0", "21",
      "--v-lat", "1", "--decel", "0.3"], "--decel"),
    (["sweep", "cut_in", "--grid", "jrc-huge"], "jrc-huge"),
    (["sweep", "cut_in", "--values", "v_ego=90;v_cut=x;dx0=1;v_lat=1"], "v_cut"),
    (["sweep", "cut_in", "--box", "v_ego=130:70"], "v_ego"),
    ([*SIM, "--dt", "0"], "--dt"),
    ([*SIM, "--dt", "5"], "--dt"),
    ([*SIM, "--dt", "1e-9"], "--dt"),
    ([*SIM, "--plot", ""], "--plot"),
    ([*SIM, "--plot", "/proc/nope/x.png"], "--plot"),
    (["sweep", "cut_in", "--values", "v_ego=90;v_cut=40;dx0=1:0:1;v_lat=1"], "stop below"),
    (["sweep", "cut_in", "--values", "v_ego=90;v_cut=40;dx0=1:5:0;v_lat=1"], "step"),
    (["sweep", "cut_in", "--values", "v_ego=90;v_cut=40;dx0=1:5;v_lat=1"], "start:stop:step"),
    (["sweep", "cut_in", "--values", "v_ego=90;v_ego=80;v_cut=40;dx0=1;v_lat=1"], "twice"),
    (["sweep", "cut_in", "--values", ""], "empty"),
    (["sweep", "cut_in", "--grid", ""], "grid"),
    (["sweep", "cut_in", "--grid", "jrc-low", "--samples", "10"], "--samples"),
    (["sweep", "cut_in", "--box", "jrc", "--samples", "100000000000"], "--samples"),
    (["sweep", "cut_in", "--box", "jrc", "--seed", "-1"], "--seed"),
    (["sweep", "cut_in", "--model", ","], "--model"),
    (["sweep", "cut_in", "--model", ""], "--model"),
    (["sweep", "cut_in", "--grid", "jrc-low", "--out", "/proc/nope"], "/proc/nope"),
    (["sweep", "cut_in", "--values",
      "v_ego=1:250:0.001;v_cut=0:250:0.01;dx0=1;v_lat=1"], "scenarios"),
]


@pytest.mark.parametrize("args,culprit", BAD)
def test_bad_input_is_one_line_exit_2(args: list[str], culprit: str,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(args))
    _, err = capsys.readouterr()
    assert info.value.code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert culprit in lines[0]
    assert "Traceback" not in err


def test_malformed_toml_writes_nothing_and_keeps_old_files(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    old = out_dir / "cut_in_mine_default.parquet"
    old.write_bytes(b"earlier results")
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid\nv_ego = [70, 90\n")
    code, _, err = run(["sweep", "cut_in", "--grid-file", str(bad), "--out", str(out_dir)],
                       capsys)
    assert code == 2 and "malformed TOML" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in out_dir.iterdir()) == [old.name]
    assert old.read_bytes() == b"earlier results"
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe[grid]\x00")
    code, _, err = run(["sweep", "cut_in", "--grid-file", str(binary)], capsys)
    assert code == 2 and "UTF-8" in err
    reversed_range = tmp_path / "reversed.toml"
    reversed_range.write_text('[grid]\nv_ego = 90\nv_cut = 40\ndx0 = {start = 5, stop = 1, '
                              'step = 1}\nv_lat = 1\n')
    code, _, err = run(["sweep", "cut_in", "--grid-file", str(reversed_range)], capsys)
    assert code == 2 and "stop below start" in err
    missing = tmp_path / "grid_missing.toml"
    missing.write_text('[grid]\nv_ego = [70]\nv_cut = [40]\ndx0 = [1]\n')
    code, _, err = run(["sweep", "cut_in", "--grid-file", str(missing)], capsys)
    assert code == 2 and "v_lat" in err


def test_no_traceback_from_the_installed_command() -> None:
    proc = subprocess.run([sys.executable, "-m", "verify.cli", "simulate", "cut_in", "--model",
                           "RSS", "--v-ego", "90", "--v-cut", "40", "--dx0", "21", "--v-lat",
                           "nan"], capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "v_lat" in proc.stderr


def test_compare_json_contract(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["compare", "cut_in_traffic", "--grid", "free", "--model",
                        "RBA,RBA_brake,IDM,TTC_rule", "--out", str(tmp_path), "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    keys = {"n", "crashes", "crash_pct", "min_ttc_mean", "min_ttc_std", "harsh_braking_share",
            "max_jerk", "lane_changes", "lane_change_crashes"}
    for name in ("RBA", "RBA_brake", "IDM", "TTC_rule"):
        assert keys <= set(data["models"][name])
    assert data["models"]["RBA"]["lane_changes"] > 0 == data["models"]["RBA_brake"]["lane_changes"]
    assert data["models"]["RBA"]["crashes"] < data["models"]["RBA_brake"]["crashes"]
    assert Path(data["files"]["comparison"]).stat().st_size > 10_000


def test_new_models_have_no_jrc_profile(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run([*SIM[:3], "RBA", *SIM[4:], "--profile", "jrc"], capsys)
    assert code == 2 and "RBA" in err and "jrc" in err
    code, _, err = run(["sweep", "cut_in_traffic", "--grid", "free", "--profile", "jrc"], capsys)
    assert code == 2 and "cut_in_traffic" in err


def test_list_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["list", "--json"], capsys)
    data = json.loads(out)
    assert code == 0 and "cut_in" in data["cases"] and "RBA" in data["models"]
    assert data["planners"] == ["MPC"] and "MPC" not in data["models"]
    assert data["cases"]["cut_in"]["grids"]["jrc-high"] == 14040


def test_outputs_are_ordinary_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import os
    import stat

    code, out, _ = run(["sweep", "cut_in", "--values", "v_ego=90;v_cut=40;dx0=1:21:10;v_lat=1",
                        "--model", "RSS", "--out", str(tmp_path), "--json"], capsys)
    assert code == 0
    mask = os.umask(0)
    os.umask(mask)
    for f in json.loads(out)["files"].values():
        assert stat.S_IMODE(Path(f).stat().st_mode) == 0o666 & ~mask
    assert not list(tmp_path.glob(".*.tmp"))


def test_python_api_errors_are_input_errors() -> None:
    from cases import InputError
    from verify.api import simulate

    base = {"v_ego": [90.0, 80.0], "v_cut": [40.0, 30.0, 20.0], "dx0": [21.0], "v_lat": [1.0]}
    with pytest.raises(InputError, match="different lengths"):
        simulate("cut_in", "RSS", base)
    with pytest.raises(InputError, match="no values"):
        simulate("cut_in", "RSS", {**base, "v_cut": [], "v_ego": [90.0]})
    with pytest.raises(InputError, match="backend"):
        simulate("cut_in", "RSS", {**base, "v_cut": [40.0], "v_ego": [90.0]}, backend="gpu")


def test_bench_mpc_json_contract_and_replay(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    from verify.api import simulate
    from verify.bench.mpc import SETS, set_points

    code, out, _ = run(["bench", "mpc", "--timing", "3", "--sample", "12", "--processes", "1",
                        "--out", str(tmp_path), "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert set(data["decision_ms"]) == {"median", "p95", "p99", "max"}
    d = data["decision_ms"]
    assert 0 < d["median"] <= d["p95"] <= d["p99"] <= d["max"]
    assert data["solves"] > 0 and data["fallbacks"] >= 0
    keys = {"n", "crashes", "avoidable_crashes", "avoidable_crashes_margin_0_5",
            "harsh_braking_share", "max_jerk", "lane_changes"}
    assert set(data["cases"]) == {"jrc-high", "jrc-low", "cut_in_traffic"}
    for name, rows in data["cases"].items():
        assert "MPC" in rows and "RBA" in rows
        for s in rows.values():
            assert keys <= set(s) and s["n"] == 12
            assert s["avoidable_crashes_margin_0_5"] <= s["avoidable_crashes"] <= s["crashes"]
        # Replay: the rows are the models' own results on the recorded scenarios.
        idx = np.asarray(data["sample_indices"][name])
        pts = {k: v[idx] for k, v in set_points(name).items()}
        replay = simulate(SETS[name][0], "RBA", pts).measures
        assert rows["RBA"]["crashes"] == int(replay["contact"].sum())
    # No lane exists to change to in the jrc grids.
    assert data["cases"]["jrc-high"]["MPC"]["lane_changes"] == 0
    for f in data["files"].values():
        assert Path(f).stat().st_size > 1_000


def test_bench_mpc_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["bench", "mpc", "--timing", "0"], capsys)
    assert code == 2 and "--timing" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(["bench", "mpc", "--sets", "jrc-high,nope"], capsys)
    assert code == 2 and "--sets" in err and "nope" in err
    assert len(err.strip().splitlines()) == 1


def test_bench_mpc_on_one_set(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["bench", "mpc", "--timing", "1", "--sample", "4", "--processes", "1",
                        "--sets", "cut_in_traffic", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert set(data["cases"]) == {"cut_in_traffic"} and data["sets"] == ["cut_in_traffic"]
    assert data["timing_scenarios"] == 1
    assert all(s["n"] == 4 for s in data["cases"]["cut_in_traffic"].values())


def test_run_sets_the_mpc_beside_the_models_on_a_sample(monkeypatch: pytest.MonkeyPatch) -> None:
    from cases import CASES
    from verify import job
    from verify.api import simulate, sweep
    from verify.registry import get_profile

    pts = {k: v[::100] for k, v in CASES["cut_in"].grids["jrc-low"].points().items()}
    result = sweep("cut_in", pts, ["RBA"], grid_name="jrc-low")
    monkeypatch.setattr(job, "MPC_RUN_SAMPLE", 15)
    sample = job.mpc_on_sample(result, get_profile("default"))
    assert list(sample.summary) == ["RBA", "MPC"] and sample.summary["MPC"]["n"] == 15
    idx = np.unique(np.linspace(0, pts["v_ego"].size - 1, 15).round().astype(int))
    np.testing.assert_array_equal(sample.measures["RBA"]["contact"],
                                  result.measures["RBA"]["contact"][idx])
    mpc = simulate("cut_in", "MPC", {k: v[idx] for k, v in pts.items()}).measures
    np.testing.assert_array_equal(sample.measures["MPC"]["contact"], mpc["contact"])
    np.testing.assert_array_equal(sample.measures["MPC"]["oracle_margin"],
                                  result.measures["RBA"]["oracle_margin"][idx])
