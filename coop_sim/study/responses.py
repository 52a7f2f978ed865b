"""The virtual cohort's questionnaire answers: a stated, seeded response model (synthetic data).

A drive's latent rating ``z`` in [-1, 1] is (:class:`coop_sim.study.model.ResponseModel`)::

    z = effect(mode) - decel_weight * (peak_decel - decel_ref) + control_bonus * pressed
        + participant offset ~ N(0, participant_sd) + drive noise ~ N(0, noise_sd), clipped to [-1, 1]

``effect`` is 0 for automated drives and ``cooperative_effect`` for cooperative ones; ``pressed``
is 1 when a cooperative drive had an intervention taken. Every item's score is then
``mid + 0.8 * half * (z + N(0, item_sd))`` on its scale (``mid`` and ``half`` the centre and half-width of
the scale's values; higher scores are the positive pole, as every shipped scale scores them),
answered at the nearest position (a reverse-keyed item from the other end). A block's
questionnaires use the mean ``z`` of its drives. The model builds in what it is given: a study
report of synthetic answers shows the model's assumptions, not people's experience.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np

from coop_sim.contracts.columns import Mode
from coop_sim.study.model import Study
from coop_sim.study.questionnaires import Questionnaire

#: How far towards a scale's ends the latent's extremes (z = +-1) answer: room for the item noise at both ends.
SPAN = 0.8


def participant_offset(study: Study, participant: int) -> float:
    return float(np.random.default_rng([study.seed, participant, 0xA5]).normal(0.0, study.responses.participant_sd))


def drive_latent(study: Study, participant: int, drive: int, mode: str, peak_decel_mps2: float | None, interventions: int) -> float:
    """The latent rating of one drive (see the module's docstring); a drive without a result is neutral braking."""
    m = study.responses
    peak = m.decel_ref_mps2 if peak_decel_mps2 is None else peak_decel_mps2
    z = (m.cooperative_effect if mode == Mode.COOPERATIVE else 0.0) - m.decel_weight_per_mps2 * (peak - m.decel_ref_mps2)
    z += m.control_bonus * (mode == Mode.COOPERATIVE and interventions > 0)
    z += participant_offset(study, participant)
    z += float(np.random.default_rng([study.seed, participant, drive, 0xD1]).normal(0.0, m.noise_sd))
    return float(np.clip(z, -1.0, 1.0))


def answers(study: Study, q: Questionnaire, participant: int, drive: int, z: float) -> list[dict[str, Any]]:
    """One row per item of ``q``: the position the model answers with at latent ``z``, and its score."""
    rng = np.random.default_rng([study.seed, participant, drive, zlib.crc32(q.name.encode())])
    lo, hi = min(q.values), max(q.values)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    out = []
    for item in q.items:
        target = mid + SPAN * half * (z + float(rng.normal(0.0, study.responses.item_sd)))
        position = q.position_for(item.number, target)
        out.append({"questionnaire": q.name, "item": item.number, "position": position, "score": q.item_score(item.number, position)})
    return out


def drive_answers(study: Study, names: Sequence[str], participant: int, drive: int, z_drive: float, z_block: float) -> list[dict[str, Any]]:
    """The rows answered after a drive: its after-drive questionnaires at the drive's latent, the
    block's at the block's mean latent."""
    out = []
    for name in names:
        z = z_block if name in study.after_block and name not in study.after_drive else z_drive
        out += answers(study, study.questionnaire(name), participant, drive, z)
    return out
