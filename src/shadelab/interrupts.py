"""Ctrl-C at the command line: honoured at any moment with one line and exit code 130, nothing written.

:func:`install` makes SIGINT record itself and raise KeyboardInterrupt. Code that catches
BaseException (trimesh's optional imports while a mesh loads) may swallow the exception, but not the
record: :func:`check` raises it again at the next checkpoint (after loading, between the tracer's
passes, before an output is written), and an error that follows a swallowed interrupt is reported as
the interrupt. A compiled pass cannot be interrupted; the tracer stops after the pass under way.
"""

from __future__ import annotations

import signal
import threading

_received = False


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, with what was left undone: the CLI prints ``shadelab: interrupted: MESSAGE``."""


def _on_sigint(signum, frame) -> None:
    global _received
    _received = True
    raise KeyboardInterrupt


def install(already_received: bool = False):
    """Record SIGINT from now on (main thread only; elsewhere nothing changes); returns the handler it
    replaced, for :func:`restore`. ``already_received``: an interrupt caught before this call."""
    global _received
    _received = already_received
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGINT, _on_sigint)


def restore(previous) -> None:
    """Put back the SIGINT handler :func:`install` replaced."""
    if previous is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, previous)


def received() -> bool:
    """Whether SIGINT arrived since :func:`install`."""
    return _received


def check() -> None:
    """Raise KeyboardInterrupt if SIGINT arrived since :func:`install` (even if it was swallowed)."""
    if _received:
        raise KeyboardInterrupt
