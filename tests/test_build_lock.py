"""The build lock of cache entries (feeddrive._util.build_lock): a second process that misses an
entry while another builds it waits and takes the first one's entry instead of building it again.
"""
import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from feeddrive._util.build_lock import entry_lock, exclusive_entry, lock_path

#: one process: misses the entry, records what it saw, builds it when it got None (optionally
#: waiting for the file ``go`` first), and reports the value it ended with as a JSON line
_PROCESS = textwrap.dedent("""
    import json, os, sys, time
    from pathlib import Path
    from feeddrive._util.build_lock import exclusive_entry

    entry, me, wait_for = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
    folder = entry.parent

    def read():
        (folder / f"read-{me}").write_text("")  # this process has read (a miss: it goes to the lock next)
        return entry.read_text() if entry.exists() else None

    with exclusive_entry(entry, read) as value:
        if value is None:
            (folder / f"locked-{me}").write_text("")
            while wait_for != "-" and not (folder / wait_for).exists():
                time.sleep(0.01)
            with open(folder / "builds", "a") as f:
                f.write(me + "\\n")
            value = f"built by {me}"
            entry.write_text(value)
    print(json.dumps({"value": value}))
""")


def _start(entry: Path, me: str, wait_for: str = "-") -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", _PROCESS, str(entry), me, wait_for], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ))


def _wait_for(path: Path, proc: subprocess.Popen) -> None:
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)


def _value(proc: subprocess.Popen) -> str:
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])["value"]


def test_a_second_process_waits_for_the_first_ones_entry(tmp_path):
    """Process A misses the entry and builds it holding the lock; process B misses it too while A
    builds (B's read happens before A writes) and then gets A's entry: one build, both values A's.
    Without the lock B would have built its own (its read found nothing)."""
    entry = tmp_path / "entry.txt"
    a = _start(entry, "A", wait_for="go")
    _wait_for(tmp_path / "locked-A", a)
    b = _start(entry, "B")
    _wait_for(tmp_path / "read-B", b)         # B missed the entry, A has not written it yet
    assert not entry.exists() and b.poll() is None
    (tmp_path / "go").write_text("")
    assert _value(a) == "built by A"
    assert _value(b) == "built by A"
    assert (tmp_path / "builds").read_text().split() == ["A"]
    assert lock_path(entry).exists() and (lock_path(entry).stat().st_mode & 0o777) == 0o600


def test_an_entry_that_is_there_is_read_once_and_without_the_lock(tmp_path):
    entry = tmp_path / "e.txt"
    entry.write_text("x")
    reads = []
    with exclusive_entry(entry, lambda: reads.append(1) or entry.read_text()) as value:
        assert value == "x"
    assert reads == [1] and not lock_path(entry).exists()


def test_a_miss_unchanged_while_waiting_is_not_read_again(tmp_path):
    """An absent (or unusable) entry that nobody wrote meanwhile is read once: an unusable entry
    is reported once, not once per read."""
    entry = tmp_path / "e.txt"
    reads = []
    with exclusive_entry(entry, lambda: reads.append(1)) as value:
        assert value is None
    assert reads == [1]


def test_the_lock_is_reentrant_within_a_process(tmp_path):
    """A build that reaches its own entry again (the modal model's mesh and its reduction) does not
    wait for itself."""
    entry = tmp_path / "e.npz"
    with entry_lock(entry) as held:
        with entry_lock(entry) as again:
            with exclusive_entry(entry, lambda: None) as value:
                assert held and again and value is None


def test_a_lock_file_that_cannot_be_made_runs_the_block_without_the_lock(tmp_path):
    """A cache that cannot be written (here: its folder is missing) builds without the lock, as
    every process did before, instead of failing."""
    runs = []
    with exclusive_entry(tmp_path / "missing" / "e.npz", lambda: None) as value:
        runs.append(value)
    with entry_lock(tmp_path / "missing" / "e.npz") as held:
        assert held is False
    assert runs == [None] and not (tmp_path / "missing").exists()
