"""The measured docs from a batch dataset: one reader per doc, each writing its Markdown block.

    python -m coop_sim.evaluation.docs READER --dataset OUT [--modes a,b] [--out docs/FILE.md]

READER is ``modes`` (``--modes``: which modes to tabulate), ``claims``, ``conditioning``,
``prediction``, ``need`` (peak braking beside the cut-ins' kinematic need), ``actors``,
``obstacles`` (collisions in the obstacle family, avoidable or not), ``planners`` (the two
planners side by side: claims, lateral profile, braking against the need),
``safety`` (a batch made with ``--sumo-output ssm``), ``styles`` (cooperative by the virtual
participant's style), ``selections`` (the runs' selections by distance) or ``false_injections``
(what a wrong or a right injection costs where leaving the lane is not free). The runs come first, from ``coop-sim batch`` and ``coop-sim sweep`` (the Makefile's
``eval-*`` targets run both steps); a reader never simulates.

With ``--out`` the doc gets, beside the reader's block, its provenance (block ``<block>_provenance``):
the commits the runs were made at (the dataset's ``git_revision``) and the exact command that wrote
the block. ``tests/unit/test_provenance.py`` checks that every generated doc names commits of the
repository and the command.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from coop_sim.contracts.errors import CoopSimError
from coop_sim.evaluation import (
    actors,
    conditioning,
    driver_styles,
    false_injection_cost,
    modes,
    need_table,
    obstacles,
    paper_claims,
    planners,
    prediction_quality,
    safety_metrics,
    selection_accuracy,
)
from coop_sim.evaluation.dataset import Dataset
from coop_sim.evaluation.tables import update_markdown_block

#: reader -> (its Markdown block, the table from a dataset and the --modes list)
READERS: dict[str, tuple[str, Callable[[Dataset, list[str]], str]]] = {
    "modes": (modes.BLOCK, modes.markdown),
    "claims": (paper_claims.BLOCK, lambda ds, _: paper_claims.markdown(ds)),
    "conditioning": (conditioning.BLOCK, lambda ds, _: conditioning.markdown(ds)),
    "prediction": (prediction_quality.BLOCK, lambda ds, _: prediction_quality.markdown(ds)),
    "need": (need_table.BLOCK, lambda ds, _: need_table.markdown(ds)),
    "actors": (actors.BLOCK, lambda ds, _: actors.markdown(ds)),
    "obstacles": (obstacles.BLOCK, lambda ds, _: obstacles.markdown(ds)),
    "planners": (planners.BLOCK, lambda ds, _: planners.markdown(ds)),
    "safety": (safety_metrics.BLOCK, lambda ds, _: safety_metrics.markdown(ds)),
    "styles": (driver_styles.BLOCK, driver_styles.markdown),
    "selections": (selection_accuracy.BLOCK_RUNS, selection_accuracy.markdown),
    "false_injections": (false_injection_cost.BLOCK, lambda ds, _: false_injection_cost.markdown(ds)),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("reader", choices=sorted(READERS))
    ap.add_argument("--dataset", type=Path, required=True, help="the batch dataset the runs are in")
    ap.add_argument("--modes", default="reactive,automated", help="modes: the modes to tabulate")
    ap.add_argument("--out", type=Path, default=None, help="write the table into this Markdown file")
    args = ap.parse_args(argv)
    block, read = READERS[args.reader]
    try:
        ds = Dataset.open(args.dataset)
        text = read(ds, [m for m in args.modes.split(",") if m])
    except (CoopSimError, OSError, KeyError) as exc:
        print(f"{args.reader}: error: {exc}", file=sys.stderr)
        return 2
    ds.warn(args.reader)
    print(text)
    if args.out is not None:
        update_markdown_block(args.out, block, text)
        update_markdown_block(args.out, f"{block}_provenance", provenance(ds, argv))
    return 0


def provenance(ds: Dataset, argv: list[str] | None) -> str:
    """The provenance line: the runs' commits and the command that wrote the doc's block."""
    revisions = sorted({str(r.get("git_revision")) for r in ds.rows if r.get("git_revision")})
    command = " ".join(["python -m coop_sim.evaluation.docs", *(sys.argv[1:] if argv is None else argv)])
    runs = ", ".join(f"`{r}`" for r in revisions) or "unknown (the dataset records no git_revision)"
    return f"Runs made at commit {runs}; this block written by `{command}`."


if __name__ == "__main__":
    sys.exit(main())
