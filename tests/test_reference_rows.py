"""The jrc profile reproduces the JRC reference implementation (docs/profiles.md)."""

from __future__ import annotations

import csv
import hashlib
import json

import numpy as np
import pytest

from cases import CASES
from cases.cut_in import JRC_LAT_SPEEDS
from tests.conftest import DATA
from verify.api import simulate

RANGES = {"high": "jrc-high", "low": "jrc-low"}


def _sample_rows() -> list[dict[str, str]]:
    with (DATA / "jrc_cut_in_sample.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_sample_has_the_398_reference_rows() -> None:
    rows = _sample_rows()
    assert len(rows) == 398
    assert {r["model"] for r in rows} == {"RSS", "FSM", "CC_human_driver", "Reg157"}


@pytest.mark.parametrize("model", ["RSS", "FSM", "CC_human_driver", "Reg157"])
def test_every_sample_row_is_reproduced(model: str) -> None:
    rows = [r for r in _sample_rows() if r["model"] == model]
    lat = np.array([JRC_LAT_SPEEDS[int(r["lat_vel_index"])] for r in rows])
    # The file gives the exact binary lateral speed; the grid index must agree with it.
    assert np.array_equal(lat, [float(r["lat_vel"]) for r in rows])
    params = {
        "v_ego": [float(r["ego_kmh"]) for r in rows],
        "v_cut": [float(r["cut_kmh"]) for r in rows],
        "dx0": [float(r["long_dist"]) for r in rows],
        "v_lat": lat,
    }
    m = simulate("cut_in", model, params, profile="jrc").measures
    for i, r in enumerate(rows):
        where = f"{model} row {i}: {r}"
        assert bool(m["contact"][i]) == (r["crash"] == "True"), where
        assert int(m["crash_type"][i]) == int(r["crash_type"]), where
        assert m["min_ttc_2d"][i] == pytest.approx(float(r["min_ttc"]), abs=1e-9), where
        if model == "FSM":
            assert m["max_pfs"][i] == pytest.approx(float(r["max_pfs"]), abs=1e-12), where
            assert m["max_cfs"][i] == pytest.approx(float(r["max_cfs"]), abs=1e-12), where


def _digest(values: list[str]) -> str:
    return hashlib.sha256("\n".join(values).encode()).hexdigest()


@pytest.mark.parametrize("rng", ["high", "low"])
def test_every_row_of_the_full_cut_in_comparison(rng: str) -> None:
    """All 119,880 rows, against digests of the reference's own output (see
    tests/data/make_reference_digests.py)."""
    expected = json.loads((DATA / "jrc_reference_digests.json").read_text())["cut_in"]
    pts = CASES["cut_in"].grids[RANGES[rng]].points()
    index = np.array([JRC_LAT_SPEEDS.index(v) for v in pts["v_lat"]])
    order = np.lexsort((index, pts["dx0"], pts["v_cut"], pts["v_ego"]))
    for model in ("RSS", "FSM", "CC_human_driver", "Reg157"):
        m = simulate("cut_in", model, pts, profile="jrc").measures
        ref = expected[f"{rng}/{model}"]
        assert m["contact"].shape[0] == ref["n"]
        assert int(m["contact"].sum()) == ref["crashes"], model
        crash = [f"{bool(m['contact'][i])},{int(m['crash_type'][i])}" for i in order]
        assert _digest(crash) == ref["crash_digest"], model
        ttc = [f"{m['min_ttc_2d'][i]:.9f}" for i in order]
        assert _digest(ttc) == ref["ttc_digest"], model
        if model == "FSM":
            fuzzy = [f"{m['max_pfs'][i]:.12f},{m['max_cfs'][i]:.12f}" for i in order]
            assert _digest(fuzzy) == ref["fuzzy_digest"]


def test_cut_out_and_car_following_match_the_reference() -> None:
    expected = json.loads((DATA / "jrc_reference_digests.json").read_text())
    pts = CASES["car_following"].grids["jrc"].points()
    order = np.lexsort((pts["v_ego"], pts["decel"]))
    for model in ("RSS", "FSM", "CC_human_driver"):
        m = simulate("car_following", model, pts, profile="jrc").measures
        ref = expected["car_following"][model]
        assert int(m["contact"].sum()) == ref["crashes"]
        assert _digest([str(bool(m["contact"][i])) for i in order]) == ref["crash_digest"]
    pts = CASES["cut_out"].grids["jrc"].points()
    order = np.lexsort((pts["v_lat"], pts["dx_front"], pts["v_ego"]))
    for model in ("RSS", "FSM", "CC_human_driver"):
        m = simulate("cut_out", model, pts, profile="jrc").measures
        ref = expected["cut_out"][model]
        leader = m["leader_crash_step"] < m["steps"]
        assert int(m["contact"].sum()) == ref["crashes"]
        assert int(leader.sum()) == ref["leader_crashes"]
        assert _digest([str(bool(m["contact"][i])) for i in order]) == ref["crash_digest"]
        assert _digest([str(bool(leader[i])) for i in order]) == ref["leader_crash_digest"]
