"""Progress bars wherever a user waits: stage 1's searches, the planners' searches, the report's bootstrap.

A tqdm bar on stderr with rate and ETA that appears only after 2 s (quick work stays
silent), and never when stderr is not a terminal (logs, CI, pipes) or the run asked
for quiet (``train.progress=false``, set by the entry point through :func:`set_enabled`).
"""

from __future__ import annotations

import sys

from tqdm import tqdm

#: shown only when the work lasts longer than this (seconds)
DELAY_S = 2.0
_enabled = True


def set_enabled(on: bool) -> None:
    """``train.progress``: False silences every bar of the process."""
    global _enabled
    _enabled = bool(on)


def enabled() -> bool:
    stream = sys.stderr
    return _enabled and stream is not None and hasattr(stream, "isatty") and stream.isatty()


def bar(iterable=None, *, total=None, desc: str = "", unit: str = "it", **kwargs) -> tqdm:
    """A tqdm bar (disabled where :func:`enabled` says so); ``leave=False``: it clears when done."""
    return tqdm(iterable, total=total, desc=desc, unit=unit, delay=DELAY_S, disable=not enabled(), leave=False,
                dynamic_ncols=True, file=sys.stderr, **kwargs)
