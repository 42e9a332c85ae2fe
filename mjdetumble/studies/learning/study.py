"""Collect training runs (their train.json) into the committed study: docs/learning.json and docs/figures/learning/.

    python -m mjdetumble.studies.learning.study NAME=out/learning/RUN/train.json ... [--json docs/learning.json]
                                   [--figures docs/figures/learning]

Each run keeps its result with a short per-episode list and the curve thinned to 200 rows; its learning curve is
redrawn as ``<figures>/<NAME>.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mjdetumble.studies.learning.figure import learning_curve
from mjdetumble.util.atomic import atomic_write_json

_DROP = ("eval_episodes", "reference_episodes")
_MAX_ROWS = 200  # training-curve rows kept per run (SAC's curve has a row per vector step that ended an episode)


def collect(runs: dict[str, Path], *, json_path: Path, figures: Path) -> dict:
    """Write the study JSON and one figure per run; returns the study."""
    study: dict = {"runs": {}}
    for name, path in runs.items():
        res = json.loads(Path(path).read_text())
        learning_curve(res, figures / f"{name}.png")
        run = {k: v for k, v in res.items() if k not in _DROP}
        rows = run["curve"]["train"]
        if len(rows) > _MAX_ROWS:  # evenly thinned, the last row kept (the figure has them all)
            step = -(-len(rows) // _MAX_ROWS)
            run["curve"] = {**run["curve"], "train": rows[::step] + ([rows[-1]] if (len(rows) - 1) % step else [])}
        run["episodes"] = [{k: e[k] for k in ("return", "steps", "final_transverse_fraction", "termination_reason")}
                           for e in res.get("eval_episodes", [])]
        study["runs"][name] = run
        study["runs"][name]["figure"] = str(figures / f"{name}.png")
    atomic_write_json(json_path, study)
    return study


def main(argv: list[str] | None = None) -> int:
    """Parse the runs, collect them, print one line per run."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", metavar="NAME=TRAIN_JSON")
    ap.add_argument("--json", type=Path, default=Path("docs/learning.json"))
    ap.add_argument("--figures", type=Path, default=Path("docs/figures/learning"))
    args = ap.parse_args(argv)
    runs = {}
    for item in args.runs:
        name, sep, path = item.partition("=")
        if not sep or not Path(path).is_file():
            ap.error(f"expected NAME=TRAIN_JSON with an existing file, got {item!r}")
        runs[name] = Path(path)
    study = collect(runs, json_path=args.json, figures=args.figures)
    for name, r in study["runs"].items():
        print(f"{name:24s} {r['algo']} {r['mode']:8s} {r['env_steps']:>9d} steps {r['wall_s']:6.0f} s"
              f"  MuJoCo {r['eval_return']:+.3f}"
              f"  final f {r['final_transverse_fraction']:.3g}  ref {r['reference_return']:+.3f}")
    print(f"wrote {args.json} and {len(runs)} figures in {args.figures}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
