"""Interruption and process-level failures: signals, killed runs, workers, output folders (lock,
manifest), closed or full outputs and hostile paths.

Each probe asserts the promise: the exit code, one line naming the culprit and no traceback,
and what is left on disk (no temporary file, the earlier run's complete files or the new
run's, never a mix).  Subprocesses only where a real process is needed (signals, pipes).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import ROOT
from verify.cli import main
from verify.report.outputs import LOCK_NAME, MANIFEST_NAME
from verify.report.temps import TEMP_PREFIX

CLI = [sys.executable, "-m", "verify.cli"]
SMALL = "v_ego=90;v_cut=40;dx0=1:21:10;v_lat=1"
BIG = "v_ego=50:130:1;v_cut=10:60:1;dx0=10,30;v_lat=1"
"""8,262 scenarios: writing their rows as CSV takes about a second."""
BIG_ROWS = 81 * 51 * 2


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err: str, *culprits: str) -> str:
    """The one line of the error (after any progress lines), naming every culprit."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("  ")]
    assert len(lines) == 1, err
    for c in culprits:
        assert c in lines[0], err
    return lines[0]


def temps(folder: Path) -> list[str]:
    return [str(p) for p in folder.rglob(f"{TEMP_PREFIX}*")]


def manifest(folder: Path) -> dict[str, object]:
    doc = json.loads((folder / MANIFEST_NAME).read_text())
    assert isinstance(doc, dict)
    return doc


def results(folder: Path) -> set[str]:
    """The files in ``folder`` that are not the tool's own bookkeeping."""
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()
            and p.name not in (LOCK_NAME, MANIFEST_NAME)
            and not any(part.startswith(TEMP_PREFIX) for part in p.parts)}


def snapshot(folder: Path) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in results(folder)}


def sweep_into(folder: Path, values: str, models: str, *extra: str) -> list[str]:
    return ["sweep", "cut_in", "--values", values, "--model", models, "--out", str(folder),
            *extra]


# --- signals and kills while a sweep writes ------------------------------------------------


def _wait_for_writing(proc: subprocess.Popen[bytes], folder: Path) -> bool:
    """Waits until the run stages its files (its temporary folder appears)."""
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline:
        if temps(folder):
            return True
        time.sleep(0.005)
    return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL],
                         ids=["SIGTERM", "SIGINT", "SIGKILL"])
def test_a_signal_while_writing_leaves_the_old_files_or_the_new_ones(
        sig: signal.Signals, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "out"
    assert run(sweep_into(folder, SMALL, "RSS,FSM", "--no-plots"), capsys)[0] == 0
    old, old_files = snapshot(folder), manifest(folder)["files"]
    assert set(old) == set(old_files) and any(n.endswith(".parquet") for n in old)
    delay = random.Random().uniform(0.0, 1.2)
    proc = subprocess.Popen([*CLI, *sweep_into(folder, BIG, "RSS", "--format", "csv")],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    if _wait_for_writing(proc, folder):
        time.sleep(delay)
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    text = err.decode()
    expected = {signal.SIGTERM: (143, "cutin: terminated"),
                signal.SIGINT: (130, "cutin: interrupted"), signal.SIGKILL: (-9, None)}[sig]
    assert proc.returncode in (expected[0], 0), (delay, text)
    assert "Traceback" not in text, text
    if proc.returncode == expected[0] and expected[1] is not None:
        assert text.strip().splitlines()[-1] == expected[1], text
        assert not temps(folder), (delay, temps(folder))
    doc = manifest(folder)
    if doc["files"] == old_files:  # the earlier run's complete files, untouched
        assert snapshot(folder) == old, delay
    elif doc["complete"]:  # the new run's files, all of them and only them
        assert results(folder) == set(doc["files"])  # type: ignore[arg-type]
        rows = next(folder.glob("*.csv")).read_text().splitlines()
        assert len(rows) == BIG_ROWS + 1
    else:  # killed while moving its files into place: the manifest lists old and new
        assert sig == signal.SIGKILL and set(old_files) <= set(doc["files"])  # type: ignore
    # The next run into the folder removes what a killed run left, and every stale file.
    assert run(sweep_into(folder, SMALL, "RSS", "--no-plots", "--format", "csv"),
               capsys)[0] == 0
    assert not temps(folder)
    doc = manifest(folder)
    assert doc["complete"] and results(folder) == set(doc["files"])  # type: ignore[arg-type]
    assert not (folder / LOCK_NAME).exists()


def _children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # (a zombie has ended; its new parent reaps it)


def test_a_closed_stdout_is_one_line() -> None:
    # ``cutin list >&-`` printed an AttributeError traceback (sys.stdout is None), exit 1.
    proc = subprocess.run(["sh", "-c", f"exec {sys.executable} -m verify.cli list >&-"],
                          cwd=ROOT, capture_output=True)
    assert proc.returncode == 2
    one_line(proc.stderr.decode(), "stdout", "closed")


def test_signals_repeated_while_the_command_ends_give_its_code_and_one_line(
        tmp_path: Path) -> None:
    # A second Ctrl-C (or SIGINT after SIGTERM) once the command's line is printed used to
    # meet the restored default handlers while the interpreter shut down: the process then
    # died by SIGINT (after "cutin: terminated"), or an exit handler printed a traceback.
    # (A SIGINT that comes while a SIGTERM unwinds may take over: "interrupted", 130.)
    either = {(130, "cutin: interrupted"), (143, "cutin: terminated")}
    for first, wanted in ((signal.SIGINT, {(130, "cutin: interrupted")}),
                          (signal.SIGTERM, either)):
        proc = subprocess.Popen([*CLI, "sweep", "cut_in", "--values", BIG, "--no-plots"],
                                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        # Past the interpreter's start, when no handler of ours is in place: a fixed sleep
        # was not always enough on a loaded machine.
        assert _catches(proc, signal.SIGTERM)
        proc.send_signal(first)
        while proc.poll() is None:  # (SIGINT again and again until it is gone)
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGINT)
            time.sleep(0.0005)
        assert proc.stderr is not None
        err = proc.stderr.read().decode()
        lines = [x for x in err.splitlines() if x.strip() and not x.startswith("  ")]
        assert (proc.returncode, *lines) in wanted, err


def _catches(proc: subprocess.Popen[bytes], sig: signal.Signals) -> bool:
    """Waits until the process has a handler of its own for ``sig`` (Linux: the SigCgt mask
    of /proc/PID/status), or it ends."""
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline:
        with contextlib.suppress(OSError):
            status = Path(f"/proc/{proc.pid}/status").read_text()
            caught = next(int(line.split()[1], 16) for line in status.splitlines()
                          if line.startswith("SigCgt:"))
            if caught >> (int(sig) - 1) & 1:
                return True
        time.sleep(0.005)
    return False


def _start_with_workers(argv: list[str]) -> tuple[subprocess.Popen[bytes], list[int]]:
    proc = subprocess.Popen([*CLI, *argv], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 60
    while len(_children(proc.pid)) < 2 and time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        time.sleep(0.01)
    return proc, _children(proc.pid)


def _gone(pids: list[int], seconds: float = 5.0) -> bool:
    deadline = time.monotonic() + seconds
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.02)
    return not any(_alive(p) for p in pids)


CERTIFY = ["certify", "cut_in", "--model", "TTC_rule", "--box",
           "v_ego=110:130,v_cut=10:30,dx0=20:60", "--time-limit", "30", "--workers", "2"]
BENCH_FALSIFY = ["bench", "falsify", "--models", "RSS", "--cases", "cut_in", "--seeds", "4",
                 "--budgets", "300", "--dense", "4096", "--processes", "2"]


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("argv", [CERTIFY, BENCH_FALSIFY], ids=["certify", "bench-falsify"])
def test_workers_end_when_their_parent_is_killed(argv: list[str], tmp_path: Path) -> None:
    extra = ["--out", str(tmp_path / "out")] if argv is BENCH_FALSIFY else []
    proc, workers = _start_with_workers([*argv, *extra])
    assert len(workers) >= 2
    proc.kill()
    proc.wait()
    assert _gone(workers), [p for p in workers if _alive(p)]


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("sig,code,line", [(signal.SIGINT, 130, "cutin: interrupted"),
                                           (signal.SIGTERM, 143, "cutin: terminated")],
                         ids=["SIGINT", "SIGTERM"])
def test_a_signal_inside_a_worker_pool_is_one_line(sig: signal.Signals, code: int, line: str
                                                   ) -> None:
    proc, workers = _start_with_workers(CERTIFY)
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)  # (as a terminal's Ctrl-C: every process of the group)
    else:
        proc.send_signal(sig)  # (as kill PID)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code
    assert "Traceback" not in err.decode() and err.decode().strip().splitlines()[-1] == line
    assert _gone(workers)


# --- the lock -------------------------------------------------------------------------------


def test_a_second_run_into_a_locked_folder_fails_at_once(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running cutin holds it
        os.write(fd, b"4242\n")
        t0 = time.perf_counter()
        code, _, err = run(sweep_into(folder, SMALL, "RSS"), capsys)
        assert code == 2 and time.perf_counter() - t0 < 5
        one_line(err, "--out", str(folder), "pid 4242")
        assert results(folder) == set()
    finally:
        os.close(fd)
    assert run(sweep_into(folder, SMALL, "RSS", "--no-plots"), capsys)[0] == 0


# --- the manifest ---------------------------------------------------------------------------


def test_a_reused_folder_shows_no_stale_file_and_keeps_the_users_own(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
        ) -> None:
    monkeypatch.chdir(tmp_path)
    Path("notes.txt").write_text("mine")
    Path("sub").mkdir()
    Path("sub/data.csv").write_text("mine too")
    code, out, _ = run(["sweep", "cut_in", "--values", SMALL, "--model", "RSS,FSM", "--out",
                        ".", "--json"], capsys)
    first = set(json.loads(out)["files"])
    assert code == 0 and {"crash_map_RSS", "crash_map_FSM"} <= first
    code, out, _ = run(["sweep", "cut_in", "--values", SMALL, "--model", "RSS", "--format",
                        "csv", "--no-plots", "--out", ".", "--json"], capsys)
    second = {os.path.normpath(f) for f in json.loads(out)["files"].values()}
    assert code == 0
    assert results(Path(".")) == second | {"notes.txt", "sub/data.csv"}
    assert set(manifest(Path("."))["files"]) == second  # type: ignore[arg-type]
    assert Path("notes.txt").read_text() == "mine" and Path("sub/data.csv").read_text() == \
        "mine too"


def test_a_file_the_tool_did_not_write_is_never_replaced(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    theirs = folder / "cut_in_custom_default_summary.json"
    theirs.write_text("someone else's")
    code, _, err = run(sweep_into(folder, SMALL, "RSS", "--no-plots"), capsys)
    assert code == 2
    one_line(err, theirs.name, MANIFEST_NAME)
    assert theirs.read_text() == "someone else's" and results(folder) == {theirs.name}
    assert not temps(folder)


BAD_MANIFESTS = {
    "not JSON": "{",
    "a list": "[]",
    "missing keys": '{"files": []}',
    "extra key": '{"format": "cutin-verifier output manifest", "version": 1, '
                 '"complete": true, "files": [], "x": 1}',
    "wrong version": '{"format": "cutin-verifier output manifest", "version": 2, '
                     '"complete": true, "files": []}',
    "files not a list": '{"format": "cutin-verifier output manifest", "version": 1, '
                        '"complete": true, "files": "a"}',
    "complete not bool": '{"format": "cutin-verifier output manifest", "version": 1, '
                         '"complete": 1, "files": []}',
    "parent folder": '{"format": "cutin-verifier output manifest", "version": 1, '
                     '"complete": true, "files": ["../victim.txt"]}',
    "absolute": '{"format": "cutin-verifier output manifest", "version": 1, '
                '"complete": true, "files": ["/etc/hostname"]}',
    "own file": '{"format": "cutin-verifier output manifest", "version": 1, '
                '"complete": true, "files": [".cutin-lock"]}',
    "twice": '{"format": "cutin-verifier output manifest", "version": 1, '
             '"complete": true, "files": ["a", "a"]}',
    "not a name": '{"format": "cutin-verifier output manifest", "version": 1, '
                  '"complete": true, "files": [3]}',
    "repeated key": '{"format": "cutin-verifier output manifest", "version": 1, '
                    '"complete": true, "files": [], "files": ["victim.txt"]}',
}


@pytest.mark.parametrize("text", list(BAD_MANIFESTS.values()), ids=list(BAD_MANIFESTS))
def test_a_malformed_manifest_is_refused_and_nothing_is_touched(
        text: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / MANIFEST_NAME).write_text(text)
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    (folder / "victim.txt").write_text("keep")
    code, _, err = run(sweep_into(folder, SMALL, "RSS", "--no-plots"), capsys)
    assert code == 2
    one_line(err, MANIFEST_NAME)
    assert victim.read_text() == "keep" and (folder / "victim.txt").read_text() == "keep"
    assert (folder / MANIFEST_NAME).read_text() == text and not temps(folder)


def test_listed_files_are_never_reached_through_a_link(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    folder.mkdir()
    elsewhere.mkdir()
    (elsewhere / "victim.txt").write_text("keep")
    (folder / "link").symlink_to(elsewhere)
    (folder / MANIFEST_NAME).write_text(json.dumps(
        {"format": "cutin-verifier output manifest", "version": 1, "complete": True,
         "files": ["link/victim.txt"]}))
    assert run(sweep_into(folder, SMALL, "RSS", "--no-plots"), capsys)[0] == 0
    assert (elsewhere / "victim.txt").read_text() == "keep"


def test_a_file_is_never_written_through_a_linked_folder(tmp_path: Path) -> None:
    # ``cutin run`` writes into DIR/certify_rss/: a link there to another folder must not
    # carry the new files out of --out (nor through a listed file's folder).
    from cases.base import InputError
    from verify.report.outputs import claim, claimed_for, command_outputs, commit_outputs
    folder, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    folder.mkdir()
    elsewhere.mkdir()
    (folder / "sub").symlink_to(elsewhere)
    (folder / MANIFEST_NAME).write_text(json.dumps(
        {"format": "cutin-verifier output manifest", "version": 1, "complete": True,
         "files": ["sub/owned.json"]}))
    for name in ("new.json", "owned.json"):
        with pytest.raises(InputError, match="sub is a symbolic link"), command_outputs():
            claim(folder, "--out")
            target = folder / "sub" / name
            out = claimed_for(target)
            assert out is not None
            out.stage(target).write_text("new")
            commit_outputs()
        assert list(elsewhere.iterdir()) == [] and temps(folder) == []


def test_a_folder_where_a_listed_file_was_fails_before_anything_moves(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The summary's move used to fail after the rows had been replaced: new rows beside the
    # old summary.
    folder = tmp_path / "out"
    assert run(sweep_into(folder, SMALL, "RSS", "--no-plots"), capsys)[0] == 0
    summary = next(folder.glob("*_summary.json"))
    summary.unlink()
    summary.mkdir()
    before = snapshot(folder)
    code, _, err = run(sweep_into(folder, "v_ego=95;v_cut=40;dx0=1:21:10;v_lat=1", "RSS",
                                  "--no-plots"), capsys)
    assert code == 2
    one_line(err, summary.name, "is a folder")
    assert snapshot(folder) == before and manifest(folder)["complete"] is True


def test_the_saved_runs_are_never_written_through_a_link_or_into_a_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # bench falsify writes DIR/runs/ as it goes: through a link there the runs landed
    # outside --out; a file there failed only after every run was computed.
    argv = ["bench", "falsify", "--models", "RSS", "--cases", "cut_in", "--seeds", "1",
            "--budgets", "10", "--dense", "10", "--processes", "1", "--resume"]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for kind, make in (("a symbolic link", lambda p: p.symlink_to(elsewhere)),
                       ("not a folder", lambda p: p.write_text("mine"))):
        folder = tmp_path / kind.replace(" ", "_")
        folder.mkdir()
        make(folder / "runs")
        started = time.monotonic()
        code, _, err = run([*argv, "--out", str(folder)], capsys)
        assert code == 2 and time.monotonic() - started < 5
        one_line(err, "runs", kind)
        assert list(elsewhere.iterdir()) == [] and temps(folder) == []


def test_a_lock_file_linked_to_a_file_elsewhere_is_never_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Taking the lock truncates the lock file to write the pid: a hard link there to a file
    # outside --out used to lose that file's content.
    folder, elsewhere = tmp_path / "out", tmp_path / "precious.txt"
    folder.mkdir()
    elsewhere.write_text("keep")
    os.link(elsewhere, folder / LOCK_NAME)
    code, _, err = run(sweep_into(folder, SMALL, "RSS", "--no-plots"), capsys)
    assert code == 2
    one_line(err, LOCK_NAME)
    assert elsewhere.read_text() == "keep" and results(folder) == set()


@pytest.mark.parametrize("entry", ["b" * 256, "a/\ud800x"])
def test_a_manifest_entry_no_file_system_takes_is_refused_before_anything_moves(
        entry: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Such an entry failed only while the old files were being removed, after the new ones
    # had moved in (a lone surrogate with a traceback, exit 1), and every later run again.
    folder = tmp_path / "out"
    assert run(sweep_into(folder, SMALL, "RSS", "--no-plots"), capsys)[0] == 0
    doc = manifest(folder)
    doc["files"] = [*doc["files"], entry]  # type: ignore[misc]
    (folder / MANIFEST_NAME).write_text(json.dumps(doc))
    before = snapshot(folder)
    code, _, err = run(sweep_into(folder, "v_ego=95;v_cut=40;dx0=1:21:10;v_lat=1", "RSS",
                                  "--no-plots"), capsys)
    assert code == 2
    one_line(err, MANIFEST_NAME, "malformed")
    assert snapshot(folder) == before and manifest(folder) == doc


def test_a_fifo_named_as_a_temporary_entry_does_not_hang_the_sweep(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    os.mkfifo(folder / f"{TEMP_PREFIX}0123456789abcdef")  # (an open for reading would block)
    signal.alarm(20)  # (a hang fails the test instead of the suite)
    try:
        assert run(sweep_into(folder, SMALL, "RSS", "--no-plots"), capsys)[0] == 0
    finally:
        signal.alarm(0)
    assert temps(folder) == []


def test_stale_temporary_entries_go_and_only_those(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / f"{TEMP_PREFIX}0123456789abcdef").write_bytes(b"x" * 1000)  # a killed run's
    (folder / f"{TEMP_PREFIX}fedcba9876543210").mkdir()
    (folder / f"{TEMP_PREFIX}fedcba9876543210" / "rows.csv").write_text("half")
    live = folder / f"{TEMP_PREFIX}00000000live0000"  # a live writer's: locked
    fd = os.open(live, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)
    (folder / ".cutin-tmpish").write_text("not the tool's")
    (folder / "old.cutin-tmp-x").write_text("not the tool's")
    try:
        assert run(sweep_into(folder, SMALL, "RSS", "--no-plots"), capsys)[0] == 0
        assert [Path(t).name for t in temps(folder)] == [live.name]
    finally:
        os.close(fd)
    assert (folder / ".cutin-tmpish").exists() and (folder / "old.cutin-tmp-x").exists()


# --- full disk, closed pipe ---------------------------------------------------------------


def test_a_full_disk_while_writing_is_one_line_and_leaves_the_old_files(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
        ) -> None:
    folder = tmp_path / "out"
    assert run(sweep_into(folder, SMALL, "RSS", "--no-plots", "--format", "csv"),
               capsys)[0] == 0
    old = snapshot(folder)

    def full(_: object) -> object:
        def write(x: object) -> str:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return write

    monkeypatch.setattr("verify.report.files._formatter", full)
    code, _, err = run(sweep_into(folder, SMALL, "RSS,FSM", "--format", "csv"), capsys)
    assert code == 2
    one_line(err, "No space left on device", str(folder / "cut_in_custom_default.csv"))
    assert snapshot(folder) == old and not temps(folder)


def test_stdout_to_a_full_device_is_one_line() -> None:
    with open("/dev/full", "w") as full:
        proc = subprocess.run([*CLI, "list", "--json"], cwd=ROOT, stdout=full,
                              stderr=subprocess.PIPE, timeout=60)
    assert proc.returncode == 2
    one_line(proc.stderr.decode(), "stdout", "No space left on device")


def test_a_closed_pipe_ends_quietly() -> None:
    # (``cutin list | head``: the reader has gone before the tool writes)
    proc = subprocess.Popen([*CLI, "list"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=60) == 141
    assert err == b""


# --- paths ----------------------------------------------------------------------------------

SIM = ["simulate", "cut_in", "--model", "RSS", "--v-ego", "90", "--v-cut", "40", "--dx0", "21",
       "--v-lat", "1"]


def test_a_plot_has_the_format_its_name_says(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    from verify.report.plots.figure import plt, save

    target = tmp_path / "run.PDF"
    assert run([*SIM, "--plot", str(target)], capsys)[0] == 0
    assert target.read_bytes().startswith(b"%PDF")
    for name, magic in (("a.png", b"\x89PNG"), ("a.svg", b"<svg"), ("a.pdf", b"%PDF")):
        save(plt.figure(figsize=(1, 1)), tmp_path / name)
        assert magic in (tmp_path / name).read_bytes()[:400]
    assert not temps(tmp_path)


@pytest.mark.parametrize("name,culprit", [
    ("run.jpg", ".png"), ("run", ".png"), ("", "expected a file name"), ("/dev/full", "/dev/full"),
    ("x" * 300 + ".png", "longer than"), ("missing/" * 2 + "x" * 300 + ".svg", "longer than"),
])
def test_a_plot_that_cannot_be_written_is_refused(name: str, culprit: str, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    target = name if name.startswith("/") or not name else str(tmp_path / name)
    code, _, err = run([*SIM, "--plot", target], capsys)
    assert code == 2
    one_line(err, "--plot", culprit)


def test_a_plot_over_a_fifo_or_a_folder_is_refused(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    # A device, a fifo or a folder is never replaced by a file (as root, renaming a file over
    # /dev/full would succeed).
    fifo, folder = tmp_path / "plot.png", tmp_path / "folder.svg"
    os.mkfifo(fifo)
    folder.mkdir()
    for target in (fifo, folder):
        code, _, err = run([*SIM, "--plot", str(target)], capsys)
        assert code == 2
        one_line(err, "--plot", str(target), "not a regular file")
    assert fifo.is_fifo() and folder.is_dir() and not temps(tmp_path)


@pytest.mark.parametrize("argv", [
    ["sweep", "cut_in", "--values", SMALL, "--model", "RSS"],
    ["falsify", "cut_in", "--model", "RSS", "--budget", "5"],
    ["certify", "cut_in", "--model", "RSS", "--max-evaluations", "10"],
    ["bench", "falsify", "--models", "RSS", "--seeds", "1"],
    ["run"],
], ids=["sweep", "falsify", "certify", "bench-falsify", "run"])
def test_an_empty_out_is_an_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run([*argv, "--out", ""], capsys)
    assert code == 2
    one_line(err, "--out", "empty")


def test_bad_out_folders_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for folder, culprit in ((a_file, "not a folder"), (a_file / "sub", "Not a directory"),
                            (tmp_path / ("x" * 300), "File name too long"),
                            (tmp_path / ("x" * 200) / ("y" * 300), "File name too long")):
        code, _, err = run(sweep_into(folder, SMALL, "RSS"), capsys)
        assert code == 2, folder
        one_line(err, "--out", culprit)
    assert a_file.read_text() == "x" and not temps(tmp_path)


def _without_root_file_powers() -> None:
    """In the child before exec: drops root's power to write and search anywhere from its
    capability bounding set, so that the exec'd program is refused what an ordinary user is
    (prctl PR_CAPBSET_DROP of CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    for capability in (1, 2):
        if libc.prctl(24, capability, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def test_a_folder_without_permission_is_one_line(tmp_path: Path) -> None:
    """A real refusal, also as root (CI): the command runs in a subprocess without root's
    file powers, so the permission is refused by the kernel, not simulated."""
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "verify.cli", *sweep_into(locked / "out", SMALL, "RSS")],
            cwd=ROOT, capture_output=True, text=True, timeout=120,
            preexec_fn=_without_root_file_powers if os.geteuid() == 0 else None)
    finally:
        locked.chmod(0o755)
    assert proc.returncode == 2, proc.stderr
    one_line(proc.stderr, "--out", "Permission denied")
    assert not (locked / "out").exists()


def test_a_path_that_is_not_utf8_prints(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    folder = Path(os.fsdecode(os.fsencode(tmp_path) + b"/r\xe9sults\xff"))
    code, out, _ = run(sweep_into(folder, SMALL, "RSS", "--no-plots"), capsys)
    assert code == 0 and "\\udcff" in out
    code, out, _ = run([*sweep_into(folder, SMALL, "RSS", "--no-plots"), "--json"], capsys)
    assert code == 0 and json.loads(out)["files"]["rows"].endswith(
        "r\udce9sults\udcff/cut_in_custom_default.parquet")
    code, _, err = run([*SIM, "--plot", str(folder / "x.gif")], capsys)
    assert code == 2
    one_line(err, "\\udcff")


_ENTRY = st.one_of(st.text(alphabet="ab./\\\0-_", max_size=8),
                   st.sampled_from(["..", ".", "/", "a/../b", "a//b", "a/", ".cutin-lock",
                                    ".cutin-manifest.json", "sub/.cutin-tmp-x", "ok/name"]),
                   st.integers(), st.none())


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(files=st.lists(_ENTRY, max_size=6), complete=st.one_of(st.booleans(), st.integers()),
       extra=st.booleans())
def test_a_manifest_is_used_only_when_every_entry_is_safe(
        files: list[object], complete: object, extra: bool, tmp_path: Path) -> None:
    from cases import InputError
    from verify.report.outputs import read_manifest

    doc: dict[str, object] = {"format": "cutin-verifier output manifest", "version": 1,
                              "complete": complete, "files": files}
    if extra:
        doc["note"] = "x"
    (tmp_path / MANIFEST_NAME).write_text(json.dumps(doc))
    try:
        listed = read_manifest(tmp_path)
    except InputError as err:
        assert MANIFEST_NAME in str(err) and "\n" not in str(err)
        return
    assert not extra and isinstance(complete, bool) and len(listed) == len(files)
    for entry in listed:
        parts = entry.split("/")
        assert entry and not entry.startswith("/") and "\0" not in entry and "\\" not in entry
        assert all(p not in ("", ".", "..") for p in parts)
        assert parts[0] not in (LOCK_NAME, MANIFEST_NAME)
        assert not any(p.startswith(TEMP_PREFIX) for p in parts)


def test_a_commands_files_appear_together_at_its_end(tmp_path: Path) -> None:
    from cases import InputError
    from verify.report.files import staged, write_json
    from verify.report.outputs import claim, command_outputs, commit_outputs

    folder = tmp_path / "out"
    with command_outputs():
        claim(folder, "--out")
        with staged() as stage:  # (as cutin run: the certification's files first)
            write_json(stage.path(folder / "certify" / "summary.json"), {"a": 1})
        with staged() as stage:
            write_json(stage.path(folder / "summary.json"), {"b": 2})
        assert results(folder) == set()  # nothing shows before the command succeeds
        commit_outputs()
    assert results(folder) == {"certify/summary.json", "summary.json"}
    assert not temps(folder) and not (folder / LOCK_NAME).exists()
    # A later run whose files cannot all go in place moves none of them.
    (folder / "certify").rename(folder / "moved")
    (folder / "certify").write_text("a file where the run needs a folder")
    with command_outputs():
        claim(folder, "--out")
        with staged() as stage:
            write_json(stage.path(folder / "summary.json"), {"b": 3})
            write_json(stage.path(folder / "certify" / "summary.json"), {"a": 3})
        with pytest.raises(InputError, match="is not a folder"):
            commit_outputs()
    assert json.loads((folder / "summary.json").read_text()) == {"b": 2}
    assert manifest(folder)["files"] == ["certify/summary.json", "summary.json"]
    assert not temps(folder)


def test_a_signal_after_the_command_has_ended_changes_nothing() -> None:
    """The command's files and output are complete: a SIGTERM or SIGINT on the interpreter's
    way out must not turn exit 0 into a death by signal (the kill tests' random moments once
    hit that window)."""
    script = ("import os, signal, sys\nfrom verify.cli import main\n"
              "sys.argv = ['cutin', 'list', '--json']\ncode = main()\n"
              "os.kill(os.getpid(), signal.SIGTERM)\nos.kill(os.getpid(), signal.SIGINT)\n"
              "sys.stderr.write('still here\\n')\nsys.exit(code)\n")
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == "still here" and json.loads(proc.stdout)["cases"]


@pytest.mark.parametrize("argv", [
    [*SIM, "--plot", "y.pdf/"],
    ["export-xosc", str(ROOT / "tests" / "data" / "counterexamples" /
                        "cut_in_RSS_avoidable.json"), "--out", "a.xosc/"],
    ["export-xosc", str(ROOT / "tests" / "data" / "counterexamples" /
                        "cut_in_RSS_avoidable.json"), "--out", ""],
])
def test_a_file_name_that_is_empty_or_a_folders_is_refused(
        argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Path("y.pdf/") is y.pdf: the name as typed is checked, before anything is written."""
    monkeypatch.chdir(tmp_path)
    code, _, err = run(argv, capsys)
    assert code == 2
    one_line(err, repr(argv[-1]))
    assert not list(tmp_path.iterdir())
