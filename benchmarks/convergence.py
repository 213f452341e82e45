"""The paper's convergence experiment (sec. 3.2, figures 4 and 5): patterns A and B, both models.

    .venv/bin/python benchmarks/convergence.py [--steps 2000] [--out renders]

Writes renders/convergence_A.png, renders/convergence_B.png and renders/convergence.json, and
prints steps and milliseconds until |theta - 90| < 0.5 degrees (and the hinge closed), the final
theta and whether each of the paper's three findings holds here (origami_anim.research.experiments).
"""
import argparse
import json
import sys
from pathlib import Path

from origami_anim.research.experiments import run_convergence_experiment


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps at dt = 0.01 (default 2000: 20 s simulated)")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "renders")
    args = parser.parse_args(argv)
    summary, table = run_convergence_experiment(args.out, steps=args.steps)
    print(table)
    path = args.out / "convergence.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary, indent=2))
    tmp.replace(path)
    print(f"wrote {args.out / 'convergence_A.png'}, {args.out / 'convergence_B.png'}, {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
