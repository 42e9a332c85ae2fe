"""Regenerate the MJCF files in assets/ from mjdetumble/model/data/model.toml (qpos0 and keyframe home: Case 1)."""

from __future__ import annotations

import argparse
import sys

from mjdetumble.model.cases import load_case
from mjdetumble.model.params import load_model
from mjdetumble.model.schema import SchemaError
from mjdetumble.sim.assets import ASSETS_DIR
from mjdetumble.sim.mjcf import HOME_CASE, generate
from mjdetumble.util import exits, flags
from mjdetumble.util.atomic import atomic_write_text
from mjdetumble.util.outputs import run_main


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=flags.input_file, help="model TOML (default: the packaged model.toml)")
    parser.add_argument("--home-case", default=HOME_CASE, help="case whose initial state is qpos0 and keyframe 'home'")
    parser.add_argument("--out", type=flags.output_dir, default=ASSETS_DIR, help="output folder (default: assets/)")
    parser.add_argument("--check", action="store_true", help="only check that the files are up to date (exit 3 if not)")
    args = parser.parse_args(argv)
    try:  # a bad model or case file: one line naming the flag, nothing written
        flag = "--model"
        model = load_model(args.model)
        flag = "--home-case"
        files = generate(model, load_case(args.home_case))
    except SchemaError as exc:
        print(f"error: {flag}: {exc}", file=sys.stderr)
        return exits.BAD_INPUT
    stale = [n for n, text in files.items() if not (args.out / n).is_file() or (args.out / n).read_text() != text]
    if args.check:
        for n in stale:
            print(f"out of date: {args.out / n}")
        return exits.MISSED if stale else exits.DONE
    args.out.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        atomic_write_text(args.out / name, text)
        print(f"wrote {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
