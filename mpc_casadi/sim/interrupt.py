"""Ctrl-C during a closed-loop run: stop after the current step and keep the log.

:func:`sim.loop.run <mpc_casadi.sim.loop.run>` keeps the steps so far when a step raises an
``Exception``, but ``KeyboardInterrupt`` is no ``Exception`` and would lose them. While
:func:`deferred_sigint` is active, SIGINT only sets a flag; the progress callback of the
loop (:meth:`Interrupt.check`) then raises :class:`RunInterrupted`, an ``Exception``, at
the end of the step, and the loop returns its log with that error. A
``KeyboardInterrupt`` raised inside the controller's step itself (by code that raises it)
is turned into the same error by :class:`Guarded`.
"""

from __future__ import annotations

import copy
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


class RunInterrupted(Exception):
    """The user pressed Ctrl-C during a run."""

    def __init__(self) -> None:
        super().__init__("interrupted by the user (Ctrl-C)")


class Interrupt:
    """Whether SIGINT arrived while deferred."""

    def __init__(self) -> None:
        self.requested = False

    def check(self) -> None:
        """Raise :class:`RunInterrupted` when Ctrl-C was pressed."""
        if self.requested:
            raise RunInterrupted()


@contextmanager
def deferred_sigint() -> Iterator[Interrupt]:
    """SIGINT sets ``Interrupt.requested`` instead of raising, until the block ends.

    Outside the main thread (signal handlers cannot be set there) nothing is deferred."""
    flag = Interrupt()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum, frame) -> None:
        flag.requested = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


class Guarded:
    """A controller whose ``step`` turns a ``KeyboardInterrupt`` into
    :class:`RunInterrupted` (which the loop keeps the log for); all else is the
    controller's."""

    def __init__(self, controller) -> None:
        self._controller = controller

    def __getattr__(self, name: str):
        if name == "_controller":  # not set yet (copy.copy builds without __init__)
            raise AttributeError(name)
        return getattr(self._controller, name)

    @property
    def backend(self):
        return self._controller.backend

    @backend.setter
    def backend(self, value) -> None:
        # The loop injects solver faults by replacing the backend of a copy of its
        # controller: the copy must reach the controller that steps, not this wrapper.
        self._controller = copy.copy(self._controller)
        self._controller.backend = value

    def step(self, *args, **kwargs):
        try:
            return self._controller.step(*args, **kwargs)
        except KeyboardInterrupt:
            raise RunInterrupted() from None
