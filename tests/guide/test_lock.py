"""The run folder's lock, within one process and across a killed one."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from donutguide.guide.lock import RunFolderLocked, RunLock


def test_a_held_folder_is_refused_naming_the_holder(tmp_path):
    with RunLock(tmp_path / "run"):
        with pytest.raises(RunFolderLocked, match=rf"in use by another guider \(PID {os.getpid()}"):
            RunLock(tmp_path / "run").acquire()
    RunLock(tmp_path / "run").acquire().release()  # given back: taken again


def test_the_lock_of_a_killed_process_is_taken_over(tmp_path):
    holder = (
        "import sys, time; from donutguide.guide.lock import RunLock; "
        "RunLock(sys.argv[1]).acquire(); print('held', flush=True); time.sleep(600)"
    )
    with subprocess.Popen(
        [sys.executable, "-c", holder, str(tmp_path)], stdout=subprocess.PIPE, text=True
    ) as process:
        try:
            assert process.stdout.readline().strip() == "held"
            with pytest.raises(RunFolderLocked, match=rf"PID {process.pid}"):
                RunLock(tmp_path).acquire()
        finally:
            process.kill()  # SIGKILL: no chance to give the lock back
            process.wait()
    lock = RunLock(tmp_path).acquire()
    assert (tmp_path / "guide.lock").read_text().split()[0] == str(os.getpid())
    lock.release()
