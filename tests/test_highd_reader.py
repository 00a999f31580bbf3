"""The highD reader: every convention against the hand-written recording of tests/data/highd
(its README works out each value), and every validation error as one line naming file, row and
column."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from cases.errors import InputError
from verify.cli import main
from verify.highd import bench
from verify.highd.reader import Recording, lane_geometry, lane_numbering, read_recording

DATA = Path(__file__).parent / "data" / "highd"


@pytest.fixture(scope="module")
def rec() -> Recording:
    return read_recording(DATA, 1)


def rows_of(rec: Recording, vehicle: int) -> np.ndarray:
    return np.flatnonzero(rec.tracks["id"] == vehicle)


def test_recording_meta(rec: Recording) -> None:
    m = rec.meta
    assert (m.id, m.frame_rate, m.num_vehicles, m.num_cars, m.num_trucks) == (1, 25.0, 5, 4, 1)
    assert m.upper_markings == (2.0, 5.5, 9.0)
    assert m.lower_markings == (13.0, 16.5, 20.0)
    assert m.speed_limit == -1.0 and m.week_day == "Tue" and m.start_time == "08:38"


def test_lane_numbering_from_the_top() -> None:
    # 4 and 4 markings: 1 above, 5 between the carriageways and 9 below are not lanes
    assert lane_numbering([1, 2, 3, 4], [6, 7, 8, 9]) == {1: (2, 3, 4), 2: (6, 7, 8)}
    assert lane_numbering([1, 2, 3], [6, 7, 8]) == {1: (2, 3), 2: (5, 6)}
    assert lane_numbering([1, 2], [6, 7, 8]) == {1: (2,), 2: (4, 5)}


def test_lane_ids_lie_between_their_markings(rec: Recording) -> None:
    # laneId k lies between marking k-1 and k counted from the top over upper then lower
    markings = np.array(rec.meta.upper_markings + rec.meta.lower_markings)
    # (the strip between the carriageways, laneId nU+1, is the pair last upper, first lower)
    index = rec.tracks["laneId"]
    yc = rec.tracks["yc"]
    assert np.all((markings[index - 2] < yc) & (yc < markings[index - 1]))


def test_lane_geometry_per_direction(rec: Recording) -> None:
    up, low = rec.lanes[1], rec.lanes[2]
    # toward -x the right-hand lane is the top one (laneId 2); toward +x the bottom one (6)
    assert up.lane_ids == (2, 3) and low.lane_ids == (6, 5)
    assert up.right == (0.0, 3.5) and up.left == (3.5, 7.0) and up.y_right == 2.0
    assert low.right == (0.0, 3.5) and low.left == (3.5, 7.0) and low.y_right == 20.0
    assert lane_geometry([1.0, 4.0], [10.0, 12.0, 15.0])[2].markings == (0.0, 3.0, 5.0)


def test_box_corner_and_size(rec: Recording) -> None:
    # vehicle 2, the truck: x, y the upper-left corner, width its length 12, height its width 2.5
    r = rows_of(rec, 2)[0]
    assert rec.tracks["xc"][r] == pytest.approx(30.0 + 6.0)
    assert rec.tracks["yc"][r] == pytest.approx(17.0 + 1.25)
    v = int(np.flatnonzero(rec.vehicles["id"] == 2)[0])
    assert rec.vehicles["class"][v] == "Truck" and rec.vehicles["width"][v] == 12.0


def test_normalised_positions_both_directions(rec: Recording) -> None:
    t = rec.tracks
    one, four = rows_of(rec, 1), rows_of(rec, 4)
    # toward +x: s = xc, d = 20 - yc
    assert t["s"][one] == pytest.approx([12.0, 13.0, 14.0, 15.0])
    assert t["d"][one] == pytest.approx([1.75] * 4)
    # toward -x: s = -xc, d = yc - 2; s grows along travel for both
    assert t["s"][four] == pytest.approx([-82.0, -81.0, -80.0])
    assert t["d"][four] == pytest.approx([5.25] * 3)
    assert np.all(np.diff(t["s"][four]) > 0) and np.all(np.diff(t["s"][one]) > 0)


def test_normalised_velocities(rec: Recording) -> None:
    t = rec.tracks
    assert t["vs"][rows_of(rec, 4)] == pytest.approx([25.0] * 3)  # xVelocity -25
    assert t["vs"][rows_of(rec, 1)] == pytest.approx([25.0] * 4)
    three = rows_of(rec, 3)
    # vehicle 3 moves down the image (yVelocity +2.5) toward +x: to its right, vd = -2.5
    assert t["vd"][three] == pytest.approx([-2.5] * 3)
    assert np.diff(t["d"][three]) == pytest.approx([-0.1, -0.1])  # 2.5 m/s over 1/25 s


def test_lane_change_and_late_entry(rec: Recording) -> None:
    three = rows_of(rec, 3)
    assert list(rec.tracks["frame"][three]) == [2, 3, 4]
    assert list(rec.tracks["laneId"][three]) == [5, 5, 6]
    v = int(np.flatnonzero(rec.vehicles["id"] == 3)[0])
    assert rec.vehicles["numLaneChanges"][v] == 1 and rec.vehicles["row_start"][v] == three[0]


def test_neighbours_are_mutual(rec: Recording) -> None:
    t = rec.tracks
    at = {(int(i), int(f)): r for r, (i, f) in enumerate(zip(t["id"], t["frame"], strict=True))}
    # after the lane change vehicle 3 is between 1 and 2
    assert t["precedingId"][at[1, 4]] == 3 and t["followingId"][at[3, 4]] == 1
    assert t["precedingId"][at[3, 4]] == 2 and t["followingId"][at[2, 4]] == 3
    # before it, 3 is ahead-left of 1 and behind-left of 2; 5 is ahead-right of 4 (toward -x)
    assert t["leftPrecedingId"][at[1, 2]] == 3 and t["rightFollowingId"][at[3, 2]] == 1
    assert t["leftFollowingId"][at[2, 3]] == 3 and t["rightPrecedingId"][at[3, 3]] == 2
    assert t["rightPrecedingId"][at[4, 1]] == 5 and t["leftFollowingId"][at[5, 1]] == 4
    # and a vehicle ahead has the larger s
    assert t["s"][at[5, 1]] > t["s"][at[4, 1]] and t["s"][at[3, 4]] > t["s"][at[1, 4]]


def test_none_markers(rec: Recording) -> None:
    t, v = rec.tracks, rec.vehicles
    lead = rows_of(rec, 2)
    assert np.all(t["precedingId"][lead] == 0) and np.all(t["dhw"][lead] == 0)
    assert np.all(t["thw"][lead] == 0) and np.all(t["ttc"][lead] == 0)
    assert list(v["minDHW"][v["id"] >= 4]) == [-1.0, -1.0]
    # dhw as written: the bumper gap of vehicle 1 to the truck ahead, 30 - (10 + 4) at frame 1
    assert t["dhw"][rows_of(rec, 1)[0]] == pytest.approx(16.0)


# --- validation -----------------------------------------------------------------------------


def copy(tmp_path: Path) -> Path:
    folder = tmp_path / "rec"
    shutil.copytree(DATA, folder)
    return folder


def edit(folder: Path, name: str, row: int, column: str, value: str) -> None:
    path = folder / name
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[row].split(",")
    cells[header.index(column)] = value
    lines[row] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def refused(folder: Path, *fragments: str) -> str:
    with pytest.raises(InputError) as err:
        read_recording(folder, 1)
    message = str(err.value)
    assert "\n" not in message
    for f in fragments:
        assert f in message, message
    return message


TRACKS, META, RMETA = "01_tracks.csv", "01_tracksMeta.csv", "01_recordingMeta.csv"


@pytest.mark.parametrize(("name", "row", "column", "value", "expected"), [
    (TRACKS, 3, "x", "abc", "not a number"),
    (TRACKS, 5, "dhw", "", "not a number"),
    (TRACKS, 2, "laneId", "6.5", "not an integer"),
    (TRACKS, 4, "y", "nan", "not finite"),
    (TRACKS, 9, "frame", "5", "frame gap"),
    (TRACKS, 1, "precedingId", "3", "vehicle 3 is not in frame 1"),
    (TRACKS, 1, "followingId", "-2", "vehicle -2 is not in frame 1"),
    (TRACKS, 1, "followingId", "9223372036854775807", "not in frame 1"),
    (TRACKS, 1, "laneId", "1_0", "not an integer"),
    (META, 2, "numFrames", "99999999999", "out of range"),
    (META, 2, "finalFrame", "900000", "not finalFrame - initialFrame + 1"),
    (TRACKS, 12, "rightPrecedingId", "3", "vehicle 3 is not in frame 1"),
    (TRACKS, 12, "laneId", "5", "not a lane of driving direction 1"),
    (TRACKS, 12, "laneId", "1", "not a lane"),
    (TRACKS, 7, "laneId", "4", "not a lane of driving direction 2"),
    (TRACKS, 13, "xVelocity", "25.0", "against drivingDirection 1"),
    (TRACKS, 6, "width", "4.0", "the tracksMeta says 12.0"),
    (META, 3, "numFrames", "4", "not finalFrame - initialFrame + 1"),
    (META, 2, "class", "Bus", "one of Car, Truck"),
    (META, 1, "minTTC", "x", "not a number"),
    (RMETA, 1, "frameRate", "fast", "not a number"),
    (RMETA, 1, "numVehicles", "6", "not numCars + numTrucks"),
    (RMETA, 1, "upperLaneMarkings", "2.0;9.0;5.5", "markings must increase"),
])
def test_bad_value_named(tmp_path: Path, name: str, row: int, column: str, value: str,
                         expected: str) -> None:
    folder = copy(tmp_path)
    edit(folder, name, row, column, value)
    message = refused(folder, expected)
    assert name in message
    # the row is named where one cell is at fault (the xVelocity check names the track's row)
    if "gap" in expected or "not a" in expected or "tracksMeta says" in expected:
        assert f"row {row}" in message and repr(column) in message


def test_direction_against_the_tracks(tmp_path: Path) -> None:
    # vehicle 4 said to drive toward +x: its first row's lane is not of that carriageway
    folder = copy(tmp_path)
    edit(folder, META, 4, "drivingDirection", "2")
    refused(folder, TRACKS, "row 12, column 'laneId'", "driving direction 2 of vehicle 4")


def test_row_and_column_named_exactly(tmp_path: Path) -> None:
    folder = copy(tmp_path)
    edit(folder, TRACKS, 10, "leftFollowingId", "7")
    assert refused(folder).endswith(f"{TRACKS}: row 10, column 'leftFollowingId': vehicle 7 is "
                                    "not in frame 3")


@pytest.mark.parametrize("name", [TRACKS, META, RMETA])
def test_missing_column(tmp_path: Path, name: str) -> None:
    folder = copy(tmp_path)
    path = folder / name
    lines = path.read_text().splitlines()
    lines[0] = lines[0].replace("id,", "ident,", 1)
    path.write_text("\n".join(lines) + "\n")
    refused(folder, name, "column 'id' missing")


def test_rows_against_tracks_meta(tmp_path: Path) -> None:
    folder = copy(tmp_path)
    path = folder / TRACKS
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-1]) + "\n")  # vehicle 5 loses its last frame
    refused(folder, TRACKS, "16 rows", "add up to 17")
    lines[1], lines[5] = lines[5], lines[1]  # a vehicle's rows out of order
    path.write_text("\n".join(lines) + "\n")
    refused(folder, TRACKS, "row 1, column 'id'", "vehicle 1 is due")


def test_meta_promising_more_rows(tmp_path: Path) -> None:
    folder = copy(tmp_path)
    edit(folder, META, 5, "finalFrame", "2000000000")
    edit(folder, META, 5, "numFrames", "2000000000")
    refused(folder, TRACKS, "17 rows", "add up to")


def test_vehicle_count_and_file_size(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    folder = copy(tmp_path)
    edit(folder, RMETA, 1, "numVehicles", "4")
    edit(folder, RMETA, 1, "numCars", "3")
    refused(folder, META, "5 vehicles", "numVehicles says 4")
    folder = copy(tmp_path / "b")
    monkeypatch.setattr("verify.highd.reader.MAX_HIGHD_TRACKS_BYTES", 100)
    refused(folder, TRACKS, "larger than the limit of 100 bytes")


def test_missing_file(tmp_path: Path) -> None:
    folder = copy(tmp_path)
    (folder / TRACKS).unlink()
    refused(folder, TRACKS, "no such file")


def test_synthetic_recording_reads(tmp_path: Path) -> None:
    rows = bench.write_recording(tmp_path, 3, vehicles=40, frames_each=60)
    rec = read_recording(tmp_path, 3)
    assert rec.rows == rows == 2400
    # every named preceding vehicle is ahead (larger s) in the same lane
    t = rec.tracks
    at = {(int(i), int(f)): r for r, (i, f) in enumerate(zip(t["id"], t["frame"], strict=True))}
    named = np.flatnonzero(t["precedingId"])
    assert named.size > 0
    for r in named:
        ahead = at[int(t["precedingId"][r]), int(t["frame"][r])]
        assert t["s"][ahead] > t["s"][r] and t["laneId"][ahead] == t["laneId"][r]


def test_cli_summary(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["highd", "read", str(DATA), "--recordings", "01", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["recordings"][0]
    assert (out["recording"], out["vehicles"], out["rows"], out["frames"]) == (1, 5, 17, 4)
    assert out["seconds"] == pytest.approx(4 / 25)
    assert out["directions"]["1"] == {"vehicles": 2, "trucks": 0, "lanes": [2, 3]}
    assert out["directions"]["2"] == {"vehicles": 3, "trucks": 1, "lanes": [6, 5]}


@pytest.mark.parametrize(("args", "culprit"), [
    (["--recordings", "09"], "09_recordingMeta.csv: no such file"),
    (["--recordings", "0"], "--recordings"),
    (["--recordings", "01,1"], "named twice"),
])
def test_cli_bad_input(args: list[str], culprit: str,
                       capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(["highd", "read", str(DATA), *args]))
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and len(err) == 1 and culprit in err[0], err


def test_cli_bad_recording_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = copy(tmp_path)
    edit(folder, TRACKS, 3, "x", "abc")
    assert main(["highd", "read", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "row 3, column 'x'" in err[0], err
