"""The order of conditions and drives per participant.

``order = "williams"``: a balanced Latin square (Williams 1949). For n conditions the first row
is 0, 1, n-1, 2, n-2, ...; row r adds r to every entry (mod n). With n even these n rows balance
first-order carry-over: every condition follows every other exactly once. With n odd the square
and its mirror image (2n rows) do. Participant k (1-based) takes row (k - 1) mod rows, so a cohort
that is a multiple of the row count is balanced. ``order = "random"``: each participant's order
is a permutation drawn with the study's seed and the participant's number.

Williams, E. J. (1949). Experimental designs balanced for the estimation of residual effects of
treatments. Australian Journal of Scientific Research A, 2(2), 149-168.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_sim.study.model import Condition, Study


def williams(n: int) -> list[list[int]]:
    """The rows of a Williams design for ``n`` conditions (n rows if n is even, 2n if odd)."""
    if n < 1:
        raise ValueError(f"a Latin square needs at least one condition, got {n}")
    first = [0]
    lo, hi = 1, n - 1
    while len(first) < n:
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    return rows if n % 2 == 0 or n == 1 else rows + [row[::-1] for row in rows]


def order_groups(study: Study) -> int:
    """How many different orders the scheme has (a cohort of a multiple of this is balanced)."""
    return len(williams(len(study.conditions))) if study.order == "williams" else 0


def condition_order(study: Study, participant: int) -> tuple[int, list[int]]:
    """(order group, condition indices in the order participant ``participant`` (1-based) drives them)."""
    n = len(study.conditions)
    if study.order == "williams":
        rows = williams(n)
        group = (participant - 1) % len(rows)
        return group, rows[group]
    rng = np.random.default_rng([study.seed, participant, 0x0D])
    return 0, [int(i) for i in rng.permutation(n)]


@dataclass(frozen=True, slots=True, kw_only=True)
class Drive:
    """One drive of a participant's session."""

    number: int
    """0 for the practice drive, then 1, 2, ... in the order driven."""
    block: int
    """0 for the practice drive, then the block (one per condition) 1, 2, ..."""
    condition: Condition
    scenario: str
    seed: int
    repetition: int
    practice: bool
    questionnaires: tuple[str, ...]
    """Answered after this drive: the study's after-drive ones, and after a block's last drive its after-block ones."""
    pause_after_s: float
    overrides: tuple[str, ...] = ()
    """The study's scenario overrides: its ``[planner]`` (every drive's) and ``[drives] set`` (not the practice drive's)."""
    driver_layers: str = "off"
    """The study's ``[drives] driver_layers``: whether the driver view shows the GUI's layers too."""


def _scenario_order(study: Study, participant: int, block: int) -> list[str]:
    if study.scenario_order == "fixed":
        return list(study.scenarios)
    rng = np.random.default_rng([study.seed, participant, block, 0x5C])
    return [study.scenarios[int(i)] for i in rng.permutation(len(study.scenarios))]


def schedule(study: Study, participant: int) -> list[Drive]:
    """Participant ``participant``'s drives (1-based participant number), the practice drive first."""
    drives: list[Drive] = []
    if study.practice is not None:
        p = study.practice
        drives.append(
            Drive(
                number=0, block=0, condition=Condition(mode=p.mode, label="practice"), scenario=p.scenario, seed=p.seed,
                repetition=1, practice=True, questionnaires=p.questionnaires, pause_after_s=study.pause_after_drive_s,
                overrides=study.planner, driver_layers=study.driver_layers,
            )
        )  # fmt: skip
    seeds = (participant,) if study.variants == "per_participant" else study.variants
    assert isinstance(seeds, tuple)
    _, order = condition_order(study, participant)
    number = 0
    for block, index in enumerate(order, start=1):
        cells = [
            (s, seed, rep) for rep in range(1, study.repetitions + 1) for s in _scenario_order(study, participant, block) for seed in seeds
        ]
        for i, (scenario, seed, rep) in enumerate(cells):
            number += 1
            last = i == len(cells) - 1
            drives.append(
                Drive(
                    number=number, block=block, condition=study.conditions[index], scenario=scenario, seed=seed, repetition=rep,
                    practice=False, questionnaires=study.after_drive + (study.after_block if last else ()),
                    pause_after_s=study.pause_after_block_s if last else study.pause_after_drive_s,
                    overrides=(*study.planner, *study.overrides), driver_layers=study.driver_layers,
                )
            )  # fmt: skip
    return drives
