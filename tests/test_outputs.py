"""What hrisim writes, and what it never touches: files and folders that are not its own,
links out of an output folder, half-written files on a full disk, children left running."""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import HANG_S, cli_env, diagram, hrisim_cli

import hrisim.core.outputs as outputs
from hrisim.core.outputs import OutputPathError, OutputWriteError, write

ROOT = Path(__file__).resolve().parents[1]
PD = ROOT / "diagrams" / "joint_pd_zeta.yaml"
LAG = diagram("lag_outer.yaml")
SWEEP = ["sweep", PD, "--grid", "pd.Kp=5,10", "--t-end", "0.2", "--workers", "1",
         "--no-bands"]


def tree(folder: Path) -> dict[str, bytes | str]:
    """Every entry below ``folder`` (links by their target), to compare before and after."""
    out = {}
    for path in sorted(folder.rglob("*")):
        key = str(path.relative_to(folder))
        out[key] = (f"-> {os.readlink(path)}" if path.is_symlink() else
                    path.read_bytes() if path.is_file() else "dir")
    return out


def leftovers(folder: Path) -> list[str]:
    """What a writer may leave only while it runs: temporary files, partial folders, locks."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if p.name.endswith((".tmp", ".part", ".lock")) or ".partial-" in p.name
                  or ".old-" in p.name)


# -- 1. an existing --out is written only when it is empty or hrisim's result -----------------
@pytest.mark.parametrize("command", [
    ["run", LAG, "--no-plots"], ["analyze", PD], ["reproduce"], SWEEP], ids=lambda c: c[0])
def test_an_out_that_is_not_an_hrisim_result_is_refused_and_kept(tmp_path, command):
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "chapter1.tex").write_text("years of work")
    (thesis / "figures").mkdir()
    (thesis / "results.csv").write_text("mine")
    before = tree(thesis)
    result = hrisim_cli(*command, "--out", thesis)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.stderr
    message = " ".join(result.stderr.split())
    assert str(thesis) in message and "chapter1.tex, figures, results.csv" in message
    assert "choose another --out" in message
    assert tree(thesis) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis"]


def test_the_current_folder_as_out_is_refused(tmp_path, monkeypatch):
    (tmp_path / "notes.txt").write_text("keep")
    monkeypatch.chdir(tmp_path)
    result = hrisim_cli("run", LAG, "--out", ".", "--no-plots")
    assert result.exit_code == 2 and "notes.txt" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_an_empty_out_and_an_earlier_result_of_the_same_kind_are_replaced(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    assert hrisim_cli("run", LAG, "--out", out, "--no-plots").exit_code == 0
    first = json.loads((out / outputs_marker()).read_text())
    assert first["kind"] == "run" and first["name"] == "res"
    assert hrisim_cli("run", LAG, "--out", out, "--no-plots", "--set",
                      "sub.int.x0=1").exit_code == 0
    assert json.loads((out / outputs_marker()).read_text())["token"] != first["token"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]
    refused = hrisim_cli("analyze", PD, "--out", out)  # a run is not an analysis
    assert refused.exit_code == 2 and "holds an hrisim run result" in refused.stderr
    assert (out / "signals.npz").exists()


def outputs_marker() -> str:
    from hrisim.core.resultdir import MARKER

    return MARKER


# -- 2. leftovers are removed only when hrisim can prove it made them ----------------------
def test_look_alike_partial_and_old_folders_are_left_alone(tmp_path):
    parent = tmp_path / "results"
    parent.mkdir()
    token = "0123456789abcdef"
    for name in (f".r.partial-{token}", f".x.partial-{token}", f".y.old-{token}",
                 ".z.old-1234", f".w.old-{token}"):
        (parent / name).mkdir()
        (parent / name / "data.txt").write_text(name)
    (parent / "w").mkdir()  # 'w' exists: an old folder of it would be deleted
    (parent / f".w.old-{token}" / ".hrisim.json").write_text(json.dumps(
        {"kind": "run", "name": "w", "token": "fedcba9876543210"}))  # not its token
    before = tree(parent)
    assert hrisim_cli("run", LAG, "--out", parent / "r", "--no-plots").exit_code == 0
    after = tree(parent)
    assert {k: v for k, v in after.items() if k != "r" and not k.startswith("r/")} == before


def test_a_killed_runs_partial_folder_is_proven_and_removed(tmp_path):
    from hrisim.core.resultdir import atomic_directory

    parent = tmp_path / "results"
    code = ("import os, sys; from hrisim.core.resultdir import atomic_directory\n"
            f"d = atomic_directory({str(parent / 'a')!r}).__enter__()\n"
            "open(os.path.join(d, 'signals.npz'), 'w').write('half'); os._exit(9)")
    assert subprocess.run([sys.executable, "-c", code], env=cli_env()).returncode == 9
    stale = [p.name for p in parent.iterdir()]
    assert len(stale) == 2 and any(".a.partial-" in n for n in stale)  # and its stale lock
    with atomic_directory(parent / "b") as tmp:
        write(tmp / "x.txt", "x")
    assert sorted(p.name for p in parent.iterdir()) == ["b"]


def test_a_result_killed_between_the_two_renames_is_put_back(tmp_path):
    from hrisim.core.resultdir import MARKER

    assert hrisim_cli("run", LAG, "--out", tmp_path / "x", "--no-plots").exit_code == 0
    token = json.loads((tmp_path / "x" / MARKER).read_text())["token"]
    (tmp_path / "x").rename(tmp_path / f".x.old-{token}")  # as a kill there leaves it
    assert hrisim_cli("run", LAG, "--out", tmp_path / "y", "--no-plots").exit_code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x", "y"]
    assert (tmp_path / "x" / "signals.npz").exists()


def test_ssp_import_refuses_an_fmus_folder_that_is_not_its_own(tmp_path, archive):
    (tmp_path / "pd_fmus").mkdir()
    (tmp_path / "pd_fmus" / "mine.fmu").write_text("mine")
    result = hrisim_cli("ssp", "import", archive, "-o", tmp_path / "pd.yaml")
    assert result.exit_code == 2 and "mine.fmu" in result.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["mine.fmu", "pd_fmus"]
    assert hrisim_cli("ssp", "import", archive, "-o", tmp_path / "other.yaml").exit_code == 0
    again = hrisim_cli("ssp", "import", archive, "-o", tmp_path / "other.yaml")
    assert again.exit_code == 0, again.output  # its own earlier import is replaced
    assert sorted(p.name for p in (tmp_path / "other_fmus").iterdir()) == [
        ".hrisim.json", "joint_pd_zeta.fmu"]


# -- 3. links are never followed out ---------------------------------------------------------
def test_a_lock_link_beside_out_is_refused_and_its_target_kept(tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("precious")
    (tmp_path / ".o.lock").symlink_to(target)
    result = hrisim_cli("run", LAG, "--out", tmp_path / "o", "--no-plots")
    assert result.exit_code == 2 and "Traceback" not in result.stderr
    assert ".o.lock is a symbolic link" in result.stderr
    assert target.read_text() == "precious" and not (tmp_path / "o").exists()


def test_a_file_that_is_not_a_lock_is_not_truncated(tmp_path):
    (tmp_path / ".o.lock").write_text("my notes")
    result = hrisim_cli("run", LAG, "--out", tmp_path / "o", "--no-plots")
    assert result.exit_code == 2 and "not an hrisim lock file" in result.stderr
    assert (tmp_path / ".o.lock").read_text() == "my notes"


@pytest.fixture
def study(tmp_path):
    out = tmp_path / "s"
    assert hrisim_cli(*SWEEP[:-1], "--seeds", "2", "--out", out).exit_code == 0
    assert (out / "plots").is_dir() and any((out / "plots").iterdir())
    return out


def test_resume_replaces_a_linked_table_and_never_writes_its_target(study, tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    for name in ("results.csv", "results.parquet"):
        (outside / name).write_text("precious")
        (study / name).unlink()
        (study / name).symlink_to(outside / name)
    result = hrisim_cli(*SWEEP[:-1], "--seeds", "2", "--out", study, "--resume")
    assert result.exit_code == 0, result.output
    assert tree(outside) == {"results.csv": b"precious", "results.parquet": b"precious"}
    assert not (study / "results.csv").is_symlink()
    assert (study / "results.csv").read_text().startswith("point,")


def test_resume_refuses_a_linked_plots_folder(study, tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    for path in (study / "plots").iterdir():
        path.unlink()
    (study / "plots").rmdir()
    (study / "plots").symlink_to(outside)
    result = hrisim_cli(*SWEEP[:-1], "--seeds", "2", "--out", study, "--resume")
    assert result.exit_code == 2 and "Traceback" not in result.stderr
    assert f"{study / 'plots'} is a symbolic link" in " ".join(result.stderr.split())
    assert list(outside.iterdir()) == [] and leftovers(study) == []


def test_the_writer_stays_inside_its_folder(tmp_path):
    assert write("figs/a.txt", "a", root=tmp_path) == tmp_path / "figs" / "a.txt"
    assert (tmp_path / "figs" / "a.txt").read_text() == "a"
    (tmp_path / "link").symlink_to(tmp_path.parent)
    for name in ("link/x.png", "/etc/x.png", "../x.png", "~/x.png", "", "figs/../../x"):
        with pytest.raises(OutputPathError):
            write(name, "x", root=tmp_path)
    assert not (tmp_path.parent / "x.png").exists()
    (tmp_path / "named").symlink_to(tmp_path.parent / "target.txt")
    (tmp_path.parent / "target.txt").write_text("kept")
    write("named", "new", root=tmp_path)  # the link itself is replaced, not its target
    assert (tmp_path.parent / "target.txt").read_text() == "kept"
    assert not (tmp_path / "named").is_symlink() and (tmp_path / "named").read_text() == "new"


# -- 4 and 6. whole files, and a full disk is one clear error --------------------------------
def full_disk(fd, data):
    os.write(fd, bytes(memoryview(data)[: len(data) // 2]))  # a part reaches the disk
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_complete_file_is_replaced_only_by_a_complete_one(tmp_path, monkeypatch):
    write(tmp_path / "page.html", "old and complete")
    monkeypatch.setattr(outputs, "write_fd", full_disk)
    with pytest.raises(OutputWriteError) as caught:
        write(tmp_path / "page.html", "new " * 10_000)
    assert (tmp_path / "page.html").read_text() == "old and complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["page.html"]
    text = str(caught.value)
    assert str(tmp_path / "page.html") in text and "No space left on device" in text
    assert "free some space" in text


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    path = tmp_path_factory.mktemp("ssp") / "pd.ssp"
    assert hrisim_cli("ssp", "export", PD, "-o", path).exit_code == 0
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("runs") / "run"
    assert hrisim_cli("run", LAG, "--out", path, "--no-plots").exit_code == 0
    return path


FULL_DISK_COMMANDS = {
    "sweep": lambda out, a, r: [*SWEEP, "--out", out / "s"],
    "fmu export": lambda out, a, r: ["fmu", "export", "planar3", "-o", out / "a.fmu"],
    "ssp export": lambda out, a, r: ["ssp", "export", PD, "-o", out / "a.ssp"],
    "ssp import": lambda out, a, r: ["ssp", "import", a, "-o", out / "imported.yaml"],
    "analyze": lambda out, a, r: ["analyze", PD, "--out", out / "analysis"],
    "graph": lambda out, a, r: ["graph", LAG, "-o", out / "g.svg"],
    "reproduce": lambda out, a, r: ["reproduce", "--out", out / "report"],
    "compare -o": lambda out, a, r: ["compare", r, r, "-o", out / "c.png"],
    "view": lambda out, a, r: ["view", r, "-o", out / "v.html"],
    "trust": lambda out, a, r: ["trust", out],
}


@pytest.mark.parametrize("name", FULL_DISK_COMMANDS)
def test_a_full_disk_is_one_clear_error_and_leaves_nothing(name, tmp_path, monkeypatch,
                                                           archive, run_dir):
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.txt").write_text("an earlier complete output")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(out / "config"))
    monkeypatch.setattr(outputs, "write_fd", full_disk)
    result = hrisim_cli(*FULL_DISK_COMMANDS[name](out, archive, run_dir))
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.stderr
    message = " ".join(result.stderr.split())
    assert message.count("error:") == 1 and "No space left on device" in message, message
    assert "could not write" in message and "choose another" in message
    assert ".partial-" not in message  # the output asked for, not a temporary name
    files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if not p.is_dir())
    assert files == ["earlier.txt"] and leftovers(out) == []


def test_a_full_disk_in_a_sweep_keeps_the_earlier_tables(study, monkeypatch):
    before = {name: (study / name).read_bytes() for name in ("results.csv", "study.json")}
    monkeypatch.setattr(outputs, "write_fd", full_disk)
    result = hrisim_cli(*SWEEP[:-1], "--seeds", "2", "--out", study, "--resume")
    assert result.exit_code == 1 and "No space left on device" in result.stderr
    assert {name: (study / name).read_bytes() for name in before} == before
    assert leftovers(study.parent) == []


# -- 5. a study folder is written by one process at a time ---------------------------------
def test_a_second_sweep_or_run_on_a_busy_folder_exits_1_with_the_owners_pid(study):
    ready = study.parent / "ready"
    code = ("import sys, time, pathlib; from hrisim.core.resultdir import OutputLock\n"
            f"with OutputLock({str(study)!r}):\n"
            f"    pathlib.Path({str(ready)!r}).touch(); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code], env=cli_env())
    try:
        deadline = time.monotonic() + 60
        while not ready.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        points = tree(study / "points")
        result = hrisim_cli(*SWEEP[:-1], "--seeds", "2", "--out", study, "--resume")
        # not bad input: the same command succeeds once the other run ends; as `run` exits
        assert result.exit_code == 1 and "Traceback" not in result.stderr
        assert f"in use by another hrisim run (pid {holder.pid})" in result.stderr
        assert tree(study / "points") == points
        run = hrisim_cli("run", PD, "--t-end", "0.1", "--out", study)
        assert run.exit_code == 1 and f"(pid {holder.pid})" in run.stderr
    finally:
        holder.kill()
        holder.wait()


# -- 7. SIGTERM and SIGKILL leave no process behind -------------------------------------------
def _sweep_process(out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hrisim.cli", "sweep", str(PD), "--grid",
         "pd.Kp=1,2,3,4,5,6,7,8", "--seeds", "4", "--t-end", "1", "--workers", "2",
         "--out", str(out)], env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)


def _children_once_points_arrive(process: subprocess.Popen, out: Path, count: int = 2):
    psutil = pytest.importorskip("psutil")
    deadline = time.monotonic() + HANG_S
    while len(list((out / "points").glob("0*.json"))) < count:
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    children = psutil.Process(process.pid).children(recursive=True)
    assert len(children) >= 3  # two workers and the resource tracker
    return psutil, children


def _none_alive(psutil, children, within: float = 10) -> list:
    _, alive = psutil.wait_procs(children, timeout=within)
    for process in alive:
        process.kill()
    return alive


def test_sigterm_stops_a_sweep_its_workers_and_resume_finishes_it(tmp_path):
    out = tmp_path / "s"
    process = _sweep_process(out)
    psutil, children = _children_once_points_arrive(process, out)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=HANG_S)
    assert process.returncode == 143 and "Traceback" not in stderr, stderr
    assert "terminated:" in stderr and "--resume" in stderr
    assert "Warning" not in stderr, stderr  # no leaked locks reported by the tracker
    assert _none_alive(psutil, children, within=5) == []
    assert leftovers(tmp_path) == []
    resumed = hrisim_cli("sweep", PD, "--grid", "pd.Kp=1,2,3,4,5,6,7,8", "--seeds", "4",
                         "--t-end", "1", "--workers", "1", "--out", out, "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert "32 points (0 failed)" in resumed.output


def test_sigkill_of_a_sweep_takes_its_workers_with_it(tmp_path):
    out = tmp_path / "s"
    process = _sweep_process(out)
    psutil, children = _children_once_points_arrive(process, out)
    process.kill()
    process.communicate(timeout=HANG_S)
    assert _none_alive(psutil, children, within=10) == []


def test_sigterm_stops_reproduce_and_leaves_nothing_partial(tmp_path):
    """SIGTERM once reproduce has written its first pictures (the Panda runs, which start
    first, about 4 s in) into its partial folder: exit 143, nothing left, and from its
    workers no traceback (an exit raised inside a finalizer) and no leaked semaphore."""
    out = tmp_path / "report"
    process = subprocess.Popen([sys.executable, "-m", "hrisim.cli", "reproduce", "--out",
                                str(out)], env=cli_env(), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + HANG_S
    while not list(tmp_path.glob(".report.partial-*/*.png")):
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=HANG_S)
    assert process.returncode == 143 and "Traceback" not in stderr, stderr
    assert "leaked semaphore" not in stderr, stderr
    assert list(tmp_path.iterdir()) == []
