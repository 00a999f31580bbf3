"""Progress on stderr (stdout holds the result, or the one JSON object of ``--json``)."""

from __future__ import annotations

import sys
import time

from verify.certify.certificate import Certificate


def sweep_progress(name: str, done: int, total: int) -> None:
    """A line per finished batch of a sweep: the model and the scenarios done."""
    print(f"  {name}: {done:,}/{total:,} scenarios", file=sys.stderr, flush=True)


class Progress:
    """A one-line progress bar on stderr (a line per tenth when stderr is not a terminal)."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.tty = sys.stderr.isatty()
        self.last = -1
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, best: float) -> None:
        step = max(1, total // 10)
        if not self.tty and done // step == self.last and done < total:
            return
        self.last = done // step
        width = 30
        filled = int(width * done / max(total, 1))
        bar = "#" * filled + "." * (width - filled)
        text = (f"  {self.label} [{bar}] {done}/{total} simulations, best {best:.4g}, "
                f"{time.perf_counter() - self.t0:.1f} s")
        if self.tty:
            print("\r" + text, end="\n" if done >= total else "", file=sys.stderr, flush=True)
        else:
            print(text, file=sys.stderr, flush=True)


class VolumeProgress:
    """A one-line progress report on stderr: decided volume over time."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.tty = sys.stderr.isatty()
        self.last = -10.0

    def __call__(self, cert: Certificate, pending: int) -> None:
        if not self.tty and cert.seconds - self.last < 10.0:
            return
        self.last = cert.seconds
        _, safe, unsafe = cert.history[-1][:3]
        text = (f"  {self.label}: {cert.seconds:5.1f} s, decided {safe + unsafe:6.1%} "
                f"(safe {safe:.1%}, unsafe {unsafe:.1%}), {cert.evaluations:,} boxes "
                f"evaluated, {pending:,} pending")
        if self.tty:
            print("\r" + text, end="", file=sys.stderr, flush=True)
        else:
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=sys.stderr)
