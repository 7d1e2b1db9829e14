"""Process plumbing shared by every Swarmlink process: the clock contract, logging, signals, and dying
with the parent."""
from __future__ import annotations

import ctypes
import functools
import gc
import logging
import os
import platform
import signal
import sys
import threading
import time
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Any, Callable, ClassVar, Iterator, Protocol, TypeVar

PARENT_PID_ENV = "SWARMLINK_PARENT_PID"
_PR_SET_PDEATHSIG = 1
PARENT_POLL_S = 0.1  # the watchdog's look at its parent (a getppid call)


T = TypeVar("T")


class Clock(Protocol):
    """The one clock contract of the loops (agent, vehicle, leader): injected, so tests drive them."""

    def now(self) -> float:
        """Monotonic seconds (any origin)."""
        ...

    def wall(self) -> float:
        """Wall-clock seconds since the Unix epoch (the swarm's shared time base)."""
        ...

    def sleep_until(self, t: float) -> None:
        """Return at monotonic time t (at once if it has passed)."""
        ...


class SystemClock:
    def now(self) -> float:
        return time.monotonic()

    def wall(self) -> float:
        return time.time()

    def sleep_until(self, t: float) -> None:
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)


@contextmanager
def collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off for the block, and back as it was after it. For a bulk build whose
    objects all stay alive until it ends (a large scenario's hundreds of thousands of YAML nodes and values): each
    collection it triggered would scan all of them again, and it makes no cycles to collect."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def settle_heap() -> None:
    """Call once before a real-time loop starts. Everything alive by then (modules, the MAVLink dialect,
    sessions, tables) is collected once and then frozen out of the garbage collector's reach (`gc.freeze`).
    A full collection then scans only what the flight allocates, not the startup objects. Without this a full
    collection, at random ticks, takes longer than a control period (bench/bench_scale.py)."""
    gc.collect()
    gc.freeze()


class RateLimitedWarnings(logging.Filter):
    """The first few warnings of each kind (logger and message template) pass; the rest are counted, not
    written: a flood of bad input can never fill the disk. The counts go to the live table and summary.json."""

    def __init__(self, first: int = 3) -> None:
        super().__init__()
        self.first = first
        self._seen: dict[str, int] = {}
        self._lock = threading.Lock()

    @staticmethod
    def kind(record: logging.LogRecord) -> str:
        return f"{record.name}: {str(record.msg)[:60]}"

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.WARNING:
            return True
        kind = self.kind(record)
        with self._lock:
            n = self._seen[kind] = self._seen.get(kind, 0) + 1
        if getattr(record, "always", False):  # a death, a lost vehicle: every one is news (log.error(..., extra=ALWAYS))
            return True
        if n == self.first:
            record.msg = f"{record.msg} (further warnings of this kind are only counted)"
        return n <= self.first

    def counts(self) -> dict[str, int]:
        """Warnings of each kind so far (those written and those only counted)."""
        with self._lock:
            return dict(self._seen)

    def clear(self) -> None:
        """Forget the counts: every kind passes its first few again."""
        with self._lock:
            self._seen.clear()


WARNINGS = RateLimitedWarnings()  # the process's one filter, installed by setup_logging
ALWAYS = {"always": True}  # logging's `extra` for a record the rate limit never holds back


class HostedTag(logging.Filter):
    """In a process hosting several agents or vehicles, each line logged while one of them runs says which
    (`class AgentTag(HostedTag, label="agent")`; `AgentTag.run(i, fn, ...)`; `with AgentTag.installed():`)."""

    label: ClassVar[str]
    current: ClassVar[ContextVar[int | None]]

    def __init_subclass__(cls, label: str, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.label, cls.current = label, ContextVar(f"hosted_{label}", default=None)

    def filter(self, record: logging.LogRecord) -> bool:
        ident = self.current.get()
        if ident is not None and not getattr(record, "hosted_tagged", False):
            record.msg, record.hosted_tagged = f"{self.label} {ident}: {record.msg}", True
        return True

    @classmethod
    def run(cls, ident: int, fn: Callable[..., T], *args: Any) -> T:
        """fn(*args), its log lines tagged with `ident`."""
        token = cls.current.set(ident)
        try:
            return fn(*args)
        finally:
            cls.current.reset(token)

    @classmethod
    @contextmanager
    def installed(cls, enabled: bool = True) -> Iterator[None]:
        """The tag on every root handler while the block runs."""
        handlers = logging.getLogger().handlers if enabled else []
        tag = cls()
        for h in handlers:
            h.addFilter(tag)
        try:
            yield
        finally:
            for h in handlers:
                h.removeFilter(tag)


def setup_logging(level: str = "INFO", name: str = "") -> None:
    logging.basicConfig(
        level=getattr(logging, level.upper(), logging.INFO),
        format=f"%(asctime)s %(levelname)s {name + ' ' if name else ''}%(name)s: %(message)s",
        stream=sys.stderr,
    )
    for handler in logging.getLogger().handlers:
        handler.addFilter(WARNINGS)


ORPHAN_SIGNAL = getattr(signal, "SIGHUP", signal.SIGTERM)  # what a child gets when its launcher dies (the terminal's hang-up, in spirit)
ORPHAN_EXIT_S = 0.5  # an orphan's last words (an agent's LAND command, the records' last flush), then it is gone


def _exit_now(code: int) -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def die_with_parent(poll_s: float = PARENT_POLL_S) -> None:
    """If started by the launcher, get ORPHAN_SIGNAL when it dies, and exit if it is already gone. An orphan stops
    as on SIGTERM (an agent asks its vehicle to land) but is gone within ORPHAN_EXIT_S whatever it was doing: a
    launcher killed outright takes every child with it at once.

    Two ways, because a Python signal handler runs only when the main thread comes back to the interpreter, which
    a blocking native call (a Zenoh put or close towards a dead peer) can delay indefinitely: the kernel sends
    ORPHAN_SIGNAL (Linux: PR_SET_PDEATHSIG), and a watchdog thread that sees the launcher gone arms the kernel's
    own timer (SIGALRM, whose default action ends the process) from its thread, then sends the signal itself."""
    want = os.environ.get(PARENT_PID_ENV)
    if not want:
        return
    if hasattr(signal, "setitimer"):
        signal.signal(signal.SIGALRM, signal.SIG_DFL)  # the orphan's end; nothing of ours handles SIGALRM
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, ORPHAN_SIGNAL) != 0:
                raise OSError(ctypes.get_errno(), "prctl")
        except (OSError, AttributeError):
            logging.getLogger(__name__).warning("prctl(PR_SET_PDEATHSIG) unavailable; watching the launcher instead")
    if str(os.getppid()) != want:  # after the prctl: a launcher that died before it sent nothing
        logging.getLogger(__name__).error("launcher (pid %s) is gone; exiting", want)
        sys.exit(1)
    threading.Thread(target=_watch_parent, args=(want, poll_s), name="parent-watchdog", daemon=True).start()


def _watch_parent(parent_pid: str, poll_s: float) -> None:
    """Re-parenting (to init or a subreaper) means the launcher died: the process ends within ORPHAN_EXIT_S."""
    while str(os.getppid()) == parent_pid:
        time.sleep(poll_s)
    arm_orphan_timer()
    logging.getLogger(__name__).error("launcher (pid %s) is gone; stopping", parent_pid)
    os.kill(os.getpid(), ORPHAN_SIGNAL)


def arm_orphan_timer() -> None:
    """The kernel ends the process ORPHAN_EXIT_S from now (an earlier timer is kept), whatever its threads do."""
    if hasattr(signal, "setitimer"):
        remaining, _ = signal.getitimer(signal.ITIMER_REAL)
        if remaining == 0.0:
            signal.setitimer(signal.ITIMER_REAL, ORPHAN_EXIT_S)
    else:
        threading.Timer(ORPHAN_EXIT_S, _exit_now, args=(128 + int(ORPHAN_SIGNAL),)).start()


class StopFlag:
    """Set by SIGTERM / SIGINT; the loops poll it and shut down in order."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.signal_name: str | None = None
        self.orphaned = False

    def install(self) -> "StopFlag":
        for sig in (signal.SIGTERM, signal.SIGINT, ORPHAN_SIGNAL):
            signal.signal(sig, self._handler)
        return self

    def _handler(self, signum: int, _frame: object) -> None:
        if signum == ORPHAN_SIGNAL and not self.orphaned:  # the launcher is gone: stop now, not in order
            self.orphaned = True
            # first the timer, and one the kernel keeps: nothing may keep an orphan alive (a log line written while
            # the interrupted code wrote to the same stream raises in here; a native call that holds the GIL,
            # such as a Zenoh session closing towards a dead peer, would starve a Python timer)
            arm_orphan_timer()
        self.signal_name = signal.Signals(signum).name
        self._event.set()

    def set(self) -> None:
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    def wait(self, timeout: float) -> bool:
        return self._event.wait(timeout)


def version_line(prog: str) -> str:
    """`--version`'s line: the program and the installed distribution's version."""
    from importlib import metadata

    try:
        version = metadata.version("swarmlink")
    except metadata.PackageNotFoundError:  # run from a source tree that was never installed
        version = "unknown (not installed)"
    return f"{prog} (Swarmlink) {version}"


@functools.cache
def source_revision() -> str:
    """The git commit (40 hex digits) of the source tree this runs from, read from .git without starting a
    process; "" when it is not a git checkout (an installed wheel)."""
    git = Path(__file__).resolve().parents[1] / ".git"
    try:
        head = (git / "HEAD").read_text().strip()
        if not head.startswith("ref: "):
            return head if _is_hash(head) else ""
        ref = head[5:]
        loose = git / ref
        if loose.exists():
            sha = loose.read_text().strip()
            return sha if _is_hash(sha) else ""
        for line in (git / "packed-refs").read_text().splitlines():
            sha, _, name = line.partition(" ")
            if name == ref and _is_hash(sha):
                return sha
    except OSError:
        pass
    return ""


def _is_hash(text: str) -> bool:
    return len(text) == 40 and all(c in "0123456789abcdef" for c in text)


def os_release() -> tuple[int, int, int]:
    """The kernel's release as (major, minor, patch), e.g. 6.1.0 (0s where it does not say)."""
    parts = []
    for piece in platform.release().replace("-", ".").split(".")[:3]:
        digits = "".join(c for c in piece if c.isdigit())
        parts.append(int(digits) if digits else 0)
    return tuple((parts + [0, 0, 0])[:3])  # type: ignore[return-value]
