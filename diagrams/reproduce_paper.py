"""The paper's experiments E1–E6 as a script: six closed-loop runs of the
Fig. 4 diagram, their metrics, Fig. 6–9 and report.md. Same as
`cdpr-drake reproduce`.

    python diagrams/reproduce_paper.py --out runs/reproduce
"""

import argparse
import sys
from pathlib import Path

# Run from a checkout without installing: the repository root holds analysis/.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from analysis.reproduce import EXPERIMENTS, reproduce  # noqa: E402

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="runs/reproduce")
    parser.add_argument(
        "--camera", choices=["geometric", "rendered"], default="geometric"
    )
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--experiments", nargs="+", default=list(EXPERIMENTS))
    parser.add_argument("--jobs", type=int, default=None)
    args = parser.parse_args()
    summary = reproduce(
        args.out,
        camera=args.camera,
        duration=args.duration,
        experiments=tuple(args.experiments),
        jobs=args.jobs,
    )
    print(f"{len(summary)} runs: {Path(args.out) / 'report.md'}")
