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
"""

from __future__ import annotations

import gc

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
