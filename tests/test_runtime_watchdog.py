"""The parent watchdog: once the launcher is gone it arms the kernel's timer from its own thread (the process ends
even if the main thread is stuck in a native call), then sends the orphan signal for the orderly stop."""
from __future__ import annotations

import os
import signal
import threading

from gcs import runtime


def test_the_watchdog_arms_the_timer_then_sends_the_orphan_signal_once_the_parent_changes(monkeypatch) -> None:
    parent = {"pid": 4242}
    events: list[str] = []
    killed = threading.Event()
    monkeypatch.setattr(runtime.os, "getppid", lambda: parent["pid"])
    monkeypatch.setattr(runtime, "arm_orphan_timer", lambda: events.append("timer"))

    def kill(pid: int, sig: int) -> None:
        if sig == runtime.ORPHAN_SIGNAL and pid == os.getpid():
            events.append("signal")
            killed.set()

    monkeypatch.setattr(runtime.os, "kill", kill)
    t = threading.Thread(target=runtime._watch_parent, args=("4242", 0.001), daemon=True)
    t.start()
    assert not killed.wait(0.02)
    parent["pid"] = 1  # re-parented to init: the launcher died
    assert killed.wait(2.0)
    t.join(2.0)
    assert events == ["timer", "signal"]


def test_the_orphan_timer_is_the_kernels_and_an_earlier_one_is_kept(monkeypatch) -> None:
    armed: list[float] = []
    monkeypatch.setattr(runtime.signal, "getitimer", lambda which: (armed[-1] if armed else 0.0, 0.0))
    monkeypatch.setattr(runtime.signal, "setitimer", lambda which, s: armed.append(s))
    runtime.arm_orphan_timer()
    runtime.arm_orphan_timer()  # already counting down: not pushed back
    assert armed == [runtime.ORPHAN_EXIT_S] and signal.getsignal(signal.SIGALRM) is not None


def test_the_source_revision_is_the_checkouts_head_and_the_os_release_is_numbers(tmp_path, monkeypatch) -> None:
    git = runtime.Path(runtime.__file__).resolve().parents[1] / ".git"
    rev = runtime.source_revision()
    if git.exists():  # a checkout (CI's clone is one): HEAD's commit, read without starting git
        head = (git / "HEAD").read_text().strip()
        assert len(rev) == 40 and (rev == head or head.startswith("ref: "))
    major, minor, patch = runtime.os_release()
    assert major > 0 and minor >= 0 and patch >= 0
