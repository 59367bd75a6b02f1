"""Ctrl-C on `slabtrack mc` and `slabtrack study`: the run ends within seconds with exit code
130, keeps every finished chunk, leaves no process behind and prints the --resume command.

Each case runs the real CLI in its own session (process group), waits until some chunks are
stored, then sends SIGINT either to the main process only (as `timeout -s INT` does) or to the
whole process group (as Ctrl-C in a terminal does).
"""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zarr

pytestmark = pytest.mark.timeout(240)

SLABTRACK = str(Path(sys.executable).with_name("slabtrack"))
CONFIG = """
[track]
length = 10.0
extension = 5.0
element_length = 0.25
[vehicle]
type = "moving_load"
speed = 5.0
clearance = 1.0
[solver]
dt = 1e-4
[random]
model = "iid"
cov = 0.2
"""


def _done_count(store: Path) -> int:
    """Samples flagged done in an mc store, or summed over the cells of a study store."""
    cells = sorted((store / "cells").glob("cell_*")) if (store / "study.json").exists() else [store]
    total = 0
    for cell in cells:
        try:
            total += int(np.asarray(zarr.open_array(cell / "done", mode="r")[...]).sum())
        except Exception:  # noqa: BLE001 - not created yet
            pass
    return total


def _alive_in_group(pgid: int) -> list[str]:
    """Processes (not zombies) of process group ``pgid``."""
    alive = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
            state = stat.rsplit(")", 1)[1].split()[0]
            if os.getpgid(int(d)) == pgid and state != "Z":
                alive.append(Path(f"/proc/{d}/cmdline").read_text().replace("\0", " ")[:120])
        except (OSError, ProcessLookupError, IndexError):
            continue
    return alive


def _foreground_sigint():
    """In the child: SIGINT as in a foreground terminal job. A test suite started in the
    background of a non-interactive shell (as a CI script may be) inherits SIGINT ignored, and
    Python leaves an ignored SIGINT ignored: the run under test would never see the signal."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt(cmd: list[str], store: Path, to_group: bool, min_done: int = 8):
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, cwd=store.parent, preexec_fn=_foreground_sigint)
    deadline = time.monotonic() + 150
    while _done_count(store) < min_done:
        assert proc.poll() is None, proc.communicate()[0]
        assert time.monotonic() < deadline, "the run stored nothing"
        time.sleep(0.2)
    before = _done_count(store)
    sent = time.monotonic()
    if to_group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail("the run did not end within 30 s of SIGINT:\n" + out[-3000:])
    took = time.monotonic() - sent
    time.sleep(1.0)
    left = _alive_in_group(proc.pid)
    return proc.returncode, out, before, _done_count(store), left, took


def _resume_line(out: str) -> list[str]:
    line = [ln for ln in out.splitlines() if ln.startswith("interrupted:")]
    assert len(line) == 1, out
    return shlex.split(line[0].split("continue with: ", 1)[1])


CASES = [("serial", None, False), ("serial", None, True), ("processes", 1, False), ("processes", 1, True),
         ("processes", 2, False), ("processes", 2, True), ("dask", 2, False), ("dask", 2, True)]


@pytest.mark.parametrize("executor, workers, to_group", CASES,
                         ids=[f"{e}-{w or 1}-{'group' if g else 'process'}" for e, w, g in CASES])
def test_mc_interrupt_keeps_finished_chunks_and_resumes(tmp_path, executor, workers, to_group):
    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG)
    store = tmp_path / "s.zarr"
    resumes = executor == "processes" and workers == 2 and to_group  # this case also runs the printed command
    # a run long enough that it cannot finish before the signal, even when a loaded machine lets
    # the workers run ahead of the process that stores their chunks; the resumed case stays short
    n = 400 if resumes else 4000
    cmd = [SLABTRACK, "mc", str(cfg), "-n", str(n), "--store", str(store), "--executor", executor,
           "--chunk-size", "4", "--no-progress"] + (["--workers", str(workers)] if workers else [])
    rc, out, before, after, left, took = _interrupt(cmd, store, to_group)
    assert rc == 130, out
    assert "Traceback" not in out and "wrote" not in out, out
    assert after >= before, f"finished chunks lost: {before} done before SIGINT, {after} after"
    assert 0 < after < n
    assert f"{after} of {n} samples are stored" in out, out
    assert not left, f"processes left behind: {left}"
    resume = _resume_line(out)
    assert resume[-1] == "--resume" and resume[1:3] == ["mc", str(cfg)]
    if resumes:  # the printed command continues the run
        res = subprocess.run([SLABTRACK, *resume[1:]], capture_output=True, text=True, timeout=200)
        assert res.returncode == 0, res.stderr
        assert _done_count(store) == 400 and "wrote" in res.stdout


STUDY_CASES = [("serial", None, False), ("processes", 2, True), ("dask", 2, True)]


@pytest.mark.parametrize("executor, workers, to_group", STUDY_CASES,
                         ids=[f"{e}-{w or 1}-{'group' if g else 'process'}" for e, w, g in STUDY_CASES])
def test_study_interrupt_keeps_finished_chunks(tmp_path, executor, workers, to_group):
    (tmp_path / "base.toml").write_text(CONFIG)
    study = tmp_path / "study.toml"
    study.write_text('[study]\nbase = "base.toml"\nn_samples = 2000\n[study.grid]\n"random.cov" = [0.1, 0.2]\n')
    store = tmp_path / "st.zarr"
    cmd = [SLABTRACK, "study", str(study), "--store", str(store), "--executor", executor, "--chunk-size", "4",
           "--no-progress"] + (["--workers", str(workers)] if workers else [])
    rc, out, before, after, left, took = _interrupt(cmd, store, to_group)
    assert rc == 130, out
    assert "Traceback" not in out and "wrote" not in out, out
    assert after >= before and 0 < after < 4000, (before, after)
    assert f"{after} of 4000 samples are stored" in out, out
    assert not left, f"processes left behind: {left}"
    resume = _resume_line(out)
    assert resume[1:3] == ["study", str(study)] and resume[-1] == "--resume"
