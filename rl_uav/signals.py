"""Stopping on request: SIGINT (Ctrl-C) and SIGTERM (a scheduler's pre-emption) caught, not fatal.

Torch-free, so the benchmark's parent process can use it without importing the training stack.
"""

from __future__ import annotations

import signal


class StopRequest:
    """Ctrl-C / SIGTERM (cluster pre-emption) ask the loop to stop at the next episode boundary.

    Stopping there keeps the checkpoint consistent, so the resumed run is the
    uninterrupted one. A second signal leaves at once; the checkpoint on disk is
    then the previous one, intact.
    """

    def __init__(self):
        self.signal: int | None = None
        self._old = {}

    @property
    def requested(self) -> bool:
        return self.signal is not None

    def _handler(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.signal = signum

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except ValueError:  # not the main thread: leave signals alone
                pass
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        return False

    @property
    def exit_status(self) -> int:
        """128 + the signal's number, as shells report it (130 for SIGINT, 143 for SIGTERM)."""
        return 128 + int(self.signal or signal.SIGINT)
