"""Regenerate docs/inputs.md from the input schemas (--check: fail if it is stale)."""

import argparse
import sys
from pathlib import Path

from mjdetumble.studies import inputs_doc
from mjdetumble.util import flags
from mjdetumble.util.outputs import run_main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=flags.output_file, default=Path(__file__).resolve().parents[1] / "docs" / "inputs.md",
                    help="where to write (default docs/inputs.md)")
    ap.add_argument("--check", action="store_true", help="only compare; exit 3 if the file differs")
    args = ap.parse_args(argv)
    if args.check:
        if not args.out.is_file():
            ap.error(f"argument --out: {args.out} does not exist (--check compares an existing page)")
        same = args.out.read_text() == inputs_doc.render()
        print(f"{args.out}: {'current' if same else 'STALE: run python scripts/inputs_doc.py'}")
        return 0 if same else 3  # util.exits.MISSED
    print(f"wrote {inputs_doc.write(args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
