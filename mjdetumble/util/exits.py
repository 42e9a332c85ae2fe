"""Every script's exit status, in one table (docs/inputs.md "Exit codes" is generated from ``EXIT_CODES``)."""

from __future__ import annotations

DONE = 0
"""Ran and met its target; everything it reports was written."""
FAILED = 1
"""Ran and could not finish (an unstable simulation, a closed loop whose run failed): nothing written."""
BAD_INPUT = 2
"""Refused before any work (a bad flag, file, model, address or option combination): nothing written."""
MISSED = 3
"""Ran, target missed: what it wrote says so (a plan that did not converge or exceeds the torque limit is written
only under a ``.unconverged`` name; a check that found differences; a capture that cannot be held)."""
INTERRUPTED = 130
"""Ctrl-C (SIGINT): running trials cancelled, the older output folder left whole (or none), finished trials kept."""
TERMINATED = 143
"""SIGTERM: as Ctrl-C."""

EXIT_CODES = (
    (DONE, "done", "ran and met its target; everything it reports was written"),
    (FAILED, "failed", "ran and could not finish (an unstable simulation, a closed-loop run that failed): "
     "nothing written"),
    (BAD_INPUT, "bad input", "refused before any work with one line on stderr (a bad flag value, an unreadable or "
     "invalid file, a bad model, an unreachable address, flags that do not apply together, an output folder in use "
     "or holding other files): nothing written"),
    (MISSED, "target missed", "ran, and what it wrote says the target was missed: a plan that did not reach the goal "
     "or needs more torque than the limit (written only as `<out>.unconverged.json`), a capture that cannot be held "
     "(`plan.py --hold-test`), a check that found differences (`crossval.py`, `reproduce.py`, `--check` modes)"),
    (INTERRUPTED, "interrupted", "Ctrl-C (SIGINT): one line; running trials are cancelled within "
     "`runner.CANCEL_S` seconds (workers terminated, not awaited); an output folder is left as it was; a sweep's "
     "finished trials are kept for `--resume`"),
    (TERMINATED, "terminated", "SIGTERM: as Ctrl-C"),
)


def markdown() -> str:
    """The exit-code table of docs/inputs.md."""
    rows = ["| code | meaning | when |", "| --- | --- | --- |"]
    rows += [f"| {code} | {name} | {text} |" for code, name, text in EXIT_CODES]
    return "\n".join(rows) + "\n"
