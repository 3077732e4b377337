"""Keep Python's cyclic garbage collector out of the control periods of a real-time loop.

CPython's collector runs whenever enough container objects have been allocated: about three
young-generation collections per 4 ms control period here, each inside whichever system
happens to allocate, plus the older generations now and then. A control period does not make
reference cycles (its temporaries are freed by reference counting; a collection after a period
finds nothing), so the collections are pure delay at random points of the period.
:class:`SlackCollector` freezes the start-up heap out of the collector, turns automatic
collection off, and collects explicitly after each step of the loop — in the slack before the
next period is due — so that cycles made anyway are still reclaimed and memory stays bounded.

``drake-fold hardware run`` installs it as the Simulator's monitor; ``drake-fold bench`` runs it
between the timed periods, exactly as the hardware loop does.

:class:`RealtimeThread` gives the loop's thread a CPU of its own and the real-time FIFO
scheduling policy, as a Linux real-time loop is run (``drake-fold hardware run --realtime``;
it needs root or an ``rtprio`` limit, and without them it says so and the loop runs as before).
On a shared 2-core host like the bench machine it does not shorten the periods: their spread
comes from the host, not from other processes here.
"""

from __future__ import annotations

import dataclasses
import gc
import os
import sys

from pydrake.systems.framework import EventStatus


class SlackCollector:
    """Collect the young generation after each step; the middle one every ``middle_every``.

    Args:
        middle_every: every this many steps, also collect generation 1 [steps].
        full_every: every this many steps, also collect generation 2 (everything not frozen)
            [steps]; 0 never. The frozen start-up heap is never scanned, so this one is
            about as cheap as the others.

    Use :meth:`start` before the loop and :meth:`stop` after it (or the object as a context
    manager); :meth:`after_step` between steps, or :meth:`monitor` as a Simulator monitor.
    """

    def __init__(self, middle_every: int = 50, full_every: int = 5000) -> None:
        if middle_every < 1 or full_every < 0:
            raise ValueError(f"middle_every must be ≥ 1 and full_every ≥ 0, got "
                             f"{middle_every}, {full_every}")
        self.middle_every = int(middle_every)
        self.full_every = int(full_every)
        self.steps = 0
        #: Unreachable objects the explicit collections found (0 when the loop makes no cycles).
        self.collected = 0
        self._was_enabled = gc.isenabled()

    def start(self) -> SlackCollector:
        """Collect and freeze what exists now (it lives as long as the loop), then stop
        automatic collection."""
        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        return self

    def stop(self) -> None:
        """Restore automatic collection (if it was on at :meth:`start`)."""
        if self._was_enabled:
            gc.enable()

    def after_step(self) -> None:
        """One step of the loop is done: collect in its slack."""
        self.steps += 1
        generation = 0
        if self.full_every and self.steps % self.full_every == 0:
            generation = 2
        elif self.steps % self.middle_every == 0:
            generation = 1
        self.collected += gc.collect(generation)

    def monitor(self, context) -> EventStatus:
        """A ``Simulator.set_monitor`` callback: :meth:`after_step` after every step."""
        self.after_step()
        return EventStatus.DidNothing()

    def __enter__(self) -> SlackCollector:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


#: SCHED_FIFO priority of the control loop: above ordinary threads, below the kernel's own
#: real-time threads (1–99; 50 is the usual choice for a user control loop).
DEFAULT_PRIORITY = 50


@dataclasses.dataclass
class Scheduling:
    """What :class:`RealtimeThread` obtained for the thread.

    Attributes:
        cpu: the CPU the thread is pinned to, or None (not pinned).
        policy: ``"SCHED_FIFO"`` or ``"SCHED_OTHER"`` (the default time-sharing policy).
        priority: the FIFO priority (0 under SCHED_OTHER).
        detail: why a setting was not obtained ("" when all were).
    """

    cpu: int | None = None
    policy: str = "SCHED_OTHER"
    priority: int = 0
    detail: str = ""

    def as_dict(self) -> dict:
        """The fields, for a JSON report."""
        return dataclasses.asdict(self)


def default_cpu() -> int | None:
    """The CPU a control loop takes by default: the highest-numbered one this process may use
    (CPU 0 serves most interrupts); None where affinity is not supported."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    return max(os.sched_getaffinity(0))


class RealtimeThread:
    """Pin the calling thread to one CPU and run it under SCHED_FIFO; restore both on exit.

    Args:
        priority: SCHED_FIFO priority (1–99); 0 keeps the time-sharing policy (pin only).
        cpu: the CPU to pin to; None for :func:`default_cpu`; -1 not to pin.

    Either setting that the OS refuses (no permission, not Linux) is skipped and reported in
    :attr:`scheduling`; the loop then runs as it would without this. Linux's real-time
    throttling (``sched_rt_runtime_us``) still leaves the other threads 5 % of the CPU, so a
    runaway loop cannot freeze the machine.
    """

    def __init__(self, priority: int = DEFAULT_PRIORITY, cpu: int | None = None) -> None:
        if not 0 <= int(priority) <= 99:
            raise ValueError(f"priority must be in 0..99, got {priority}")
        self.priority = int(priority)
        self.cpu = cpu
        self.scheduling = Scheduling()
        self._saved_affinity: set[int] | None = None
        self._saved_policy: tuple[int, int] | None = None

    def __enter__(self) -> RealtimeThread:
        problems = []
        cpu = default_cpu() if self.cpu is None else (None if self.cpu < 0 else int(self.cpu))
        if cpu is not None and hasattr(os, "sched_setaffinity"):
            try:
                self._saved_affinity = os.sched_getaffinity(0)
                os.sched_setaffinity(0, {cpu})
                self.scheduling.cpu = cpu
            except OSError as e:
                problems.append(f"CPU {cpu} not pinned ({e.strerror or e})")
        if self.priority > 0:
            if hasattr(os, "sched_setscheduler"):
                try:
                    self._saved_policy = (os.sched_getscheduler(0),
                                          os.sched_getparam(0).sched_priority)
                    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
                    self.scheduling.policy, self.scheduling.priority = "SCHED_FIFO", self.priority
                except OSError as e:
                    self._saved_policy = None
                    problems.append(f"SCHED_FIFO refused ({e.strerror or e}; needs root or "
                                    "an rtprio limit)")
            else:
                problems.append(f"SCHED_FIFO not available on {sys.platform}")
        self.scheduling.detail = "; ".join(problems)
        return self

    def __exit__(self, *exc) -> None:
        if self._saved_policy is not None:
            policy, priority = self._saved_policy
            os.sched_setscheduler(0, policy, os.sched_param(priority))
            self._saved_policy = None
        if self._saved_affinity is not None:
            os.sched_setaffinity(0, self._saved_affinity)
            self._saved_affinity = None
