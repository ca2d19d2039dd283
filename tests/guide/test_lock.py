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


def test_a_clean_stop_removes_the_lock_file(tmp_path):
    lock = RunLock(tmp_path).acquire()
    assert (tmp_path / "guide.lock").is_file()
    lock.release()
    assert not (tmp_path / "guide.lock").exists()
    lock.release()  # a second release is harmless


def test_a_failed_start_gives_the_lock_back_at_exit(tmp_path):
    failing = (
        "import sys; from donutguide.guide.lock import RunLock; "
        "RunLock(sys.argv[1]).acquire(); sys.exit('the mount did not answer')"
    )
    done = subprocess.run([sys.executable, "-c", failing, str(tmp_path)], capture_output=True)
    assert done.returncode == 1 and b"the mount did not answer" in done.stderr
    assert not (tmp_path / "guide.lock").exists()
