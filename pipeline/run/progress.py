"""Progress of a long run: a live bar on a terminal (tqdm), plain periodic lines otherwise."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """Cases done out of ``total``, their rate, the time left and the failures so far."""

    def __init__(self, total: int, done: int, stream=None, every: float = 5.0):
        self.stream = stream or sys.stderr
        self.total, self.done, self.failures = total, done, 0
        self.t0 = time.monotonic()
        self.start_done = done
        self.every, self.last = every, 0.0
        self.bar = None
        if getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm  # only for a terminal

            self.bar = tqdm(total=total, initial=done, unit="case", file=self.stream,
                            dynamic_ncols=True, smoothing=0.1)

    def update(self, n: int, failures: int) -> None:
        self.done += n
        self.failures += failures
        if self.bar is not None:
            self.bar.set_postfix(failures=self.failures, refresh=False)
            self.bar.update(n)
            return
        now = time.monotonic()
        if now - self.last >= self.every or self.done == self.total:
            self.last = now
            rate = (self.done - self.start_done) / max(now - self.t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else float("inf")
            print(f"{self.done}/{self.total} cases, {rate:.1f} cases/s, ETA {eta:.0f} s, "
                  f"{self.failures} failures", file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
