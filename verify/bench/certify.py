"""``cutin bench certify``: decided volume over time for every rule-based model on one box.

Per model one certification run of ``max(seconds)``; the figures at 10, 30, 60 and 120 s are
read from that run's progress (the state after the last round finished by then).  Each run's
certificate is re-proven by the checker (``check``: every SAFE and UNSAFE box, by itself) and
spot-checked numerically (``spot``: points inside SAFE and UNSAFE boxes, half of them in the
smallest boxes, along the decision boundary): no SAFE point may collide, every UNSAFE point
must.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from cases import InputError
from cases.base import Case
from verify.certify.certificate import Certificate, check, document
from verify.certify.search import certify
from verify.certify.spot_check import spot_check
from verify.report.certify import write_outputs
from verify.report.progress import VolumeProgress
from verify.report.sweep import safe_name

RULE_BASED = ("RSS", "FSM", "CC_human_driver", "Reg157", "IDM", "TTC_rule", "RBA")
"""The models certification covers (IDM's feedback law encloses loosely: not by default)."""
DEFAULT_MODELS = tuple(m for m in RULE_BASED if m != "IDM")


def checkpoints(text: str) -> list[float]:
    """``--seconds``: the checkpoints, sorted."""
    try:
        values = sorted({float(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise InputError(f"--seconds {text!r}: expected comma-separated numbers") from None
    if not values or values[0] <= 0:
        raise InputError(f"--seconds {text!r}: expected positive numbers")
    return values


def at(cert: Certificate, seconds: float) -> tuple[float, float, float, int, int, int]:
    """The run's state after the last round finished by ``seconds`` (zeros before any)."""
    last: tuple[float, float, float, int, int, int] = (0.0, 0.0, 0.0, 0, 0, 0)
    for entry in cert.history:
        if entry[0] <= seconds:
            last = entry
    return last




def bench_certify(case: Case, models: list[str], seconds: list[float],
                  box: dict[str, tuple[float, float]] | None, workers: int, spot: int,
                  out: Path | None
                  ) -> tuple[list[dict[str, Any]], list[Certificate], dict[str, str]]:
    """Per model one run of ``max(seconds)``, checked and spot-checked: the rows (one per
    model and checkpoint), the certificates, and (with ``out``) each certificate's file."""
    rows: list[dict[str, Any]] = []
    certs = []
    files: dict[str, str] = {}
    for model in models:
        bar = VolumeProgress(f"{model}")
        cert = certify(case, model, box, time_limit=seconds[-1], workers=workers,
                       progress=bar)
        bar.close()
        certs.append(cert)
        # (its own certificate: a plug-in's is checked with the spec it records)
        report = check(document(cert),
                       plugin=cert.model_spec if cert.plugin is not None else None)
        spotted = spot_check(cert, spot, seed=1)
        print(f"  {model}: decided {1 - cert.volume('undecided'):.1%}; checker "
              f"{'accepts' if report.ok else 'REJECTS'}; spot check {spotted['points']:,} "
              f"points, {spotted['safe']['violations'] + spotted['unsafe']['violations']} "
              "violations", file=sys.stderr, flush=True)
        for s in seconds:
            _, safe, unsafe, n_safe, n_unsafe, n_und = at(cert, s)
            rows.append({"model": model, "seconds": s, "safe": safe, "unsafe": unsafe,
                         "undecided": 1.0 - safe - unsafe,
                         "boxes": {"safe": n_safe, "unsafe": n_unsafe, "undecided": n_und},
                         "sound": bool(spotted["sound"] and report.ok),
                         "spot_points": spotted["points"],
                         "spot_violations": spotted["safe"]["violations"]
                         + spotted["unsafe"]["violations"],
                         "checker": report.ok, "evaluations": cert.evaluations})
        if out is not None:
            files[model] = write_outputs(cert, out / safe_name(model),
                                         cert.summary())["certificate"]
    return rows, certs, files
