"""The virtual cohort's questionnaire answers: a stated, seeded response model (synthetic data).

A drive's shared latent ``g`` (positive: a better experience) is
(:class:`coop_sim.study.model.ResponseModel`)::

    g = cooperative_effect * cooperative + layers_off_effect * layers_off
        - decel_weight * (peak_decel - decel_ref) + control_bonus * pressed
        + participant offset ~ N(0, participant_sd) + drive noise ~ N(0, noise_sd)

``pressed`` is 1 when a cooperative drive had an intervention taken. Each construct ``c`` (the
``construct`` of a questionnaire: comfort, workload, trust, ...) answers from its own latent::

    z_c = g + effect_c(cooperative, layers_off) + construct offset ~ N(0, construct_sd)
          + construct drive noise ~ N(0, construct_sd), clipped to [-1, 1]

so the constructs are distinct latents that share the drive's experience, and a study states an
effect per construct and factor (``[response_model.effects.<construct>]``). Every latent points to
the better pole; a scale's ``polarity`` says which end that is, so an item's score is
``mid + sign * 0.8 * half * (z_c + N(0, item_sd))`` (``mid`` and ``half`` the centre and half-width
of the scale's values, ``sign`` +1 when higher is better, -1 when higher is worse: the NASA-TLX and
the SSQ score lower in a better drive), answered at the nearest position (a reverse-keyed item from
the other end). A block's questionnaires use the mean ``g`` of its drives. The model builds in what
it is given: a study report of synthetic answers shows the model's assumptions, not people's
experience.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np

from coop_sim.contracts.columns import Mode
from coop_sim.study.model import Condition, Study
from coop_sim.study.questionnaires import Answer, Questionnaire

#: How far towards a scale's ends the latent's extremes (z = +-1) answer: room for the item noise at both ends.
SPAN = 0.8


def participant_offset(study: Study, participant: int) -> float:
    return float(np.random.default_rng([study.seed, participant, 0xA5]).normal(0.0, study.responses.participant_sd))


def drive_latent(
    study: Study, participant: int, drive: int, mode: str, peak_decel_mps2: float | None, interventions: int, layers: str = "on"
) -> float:
    """The shared latent ``g`` of one drive (see the module's docstring); a drive without a result is neutral braking."""
    m = study.responses
    peak = m.decel_ref_mps2 if peak_decel_mps2 is None else peak_decel_mps2
    z = (m.cooperative_effect if mode == Mode.COOPERATIVE else 0.0) - m.decel_weight_per_mps2 * (peak - m.decel_ref_mps2)
    z += m.layers_off_effect * (layers == "off")
    z += m.control_bonus * (mode == Mode.COOPERATIVE and interventions > 0)
    z += participant_offset(study, participant)
    z += float(np.random.default_rng([study.seed, participant, drive, 0xD1]).normal(0.0, m.noise_sd))
    return z


def construct_latent(study: Study, participant: int, drive: int, construct: str, g: float, condition: Condition | None) -> float:
    """The latent of ``construct`` in a drive (or block) of shared latent ``g``, in [-1, 1]."""
    m = study.responses
    tag = zlib.crc32(construct.encode())
    effect = 0.0 if condition is None else m.effect(construct, condition.mode == Mode.COOPERATIVE, condition.layers == "off")
    offset = float(np.random.default_rng([study.seed, participant, tag, 0xC0]).normal(0.0, m.construct_sd))
    noise = float(np.random.default_rng([study.seed, participant, drive, tag, 0xC1]).normal(0.0, m.construct_sd))
    return float(np.clip(g + effect + offset + noise, -1.0, 1.0))


def answers(study: Study, q: Questionnaire, participant: int, drive: int, z: float) -> list[dict[str, Any]]:
    """One row per item of ``q``: what the model answers at construct latent ``z`` (positive: the
    better pole). A rating item: the position nearest the target score; a slider: the target on its
    0-100 line; the unscored types a fixed answer (a number item its range's middle, a choice its
    first option, free text empty): the model has nothing to say about them."""
    rng = np.random.default_rng([study.seed, participant, drive, zlib.crc32(q.name.encode())])
    out = []
    for item in q.items:
        noisy = z + float(rng.normal(0.0, study.responses.item_sd))
        if item.kind == "scale":
            lo, hi = min(q.values), max(q.values)
            target = (lo + hi) / 2 + q.sign * SPAN * (hi - lo) / 2 * noisy
            a = q.check(item.number, q.position_for(item.number, target))
        elif item.kind == "slider":
            target = 50.0 + q.sign * SPAN * 50.0 * noisy
            a = q.check(item.number, round(float(np.clip(100.0 - target if item.number in q.reverse else target, 0.0, 100.0)), 1))
        elif item.kind == "number":
            mid = (item.lo + item.hi) / 2
            a = q.check(item.number, int(mid) if item.integer else mid)
        else:
            a = q.check(item.number, 1 if item.kind == "choice" else "")
        out.append(answer_row(q.name, a))
    return out


def answer_row(questionnaire: str, a: Answer) -> dict[str, Any]:
    """An answer as a row of the ``responses`` table (without its drive's columns)."""
    return {"questionnaire": questionnaire, "item": a.item, "kind": a.kind, "position": a.position, "value": a.value, "text": a.text,
            "score": a.score}  # fmt: skip


def drive_answers(
    study: Study, names: Sequence[str], participant: int, drive: int, g_drive: float, g_block: float, condition: Condition | None = None
) -> list[dict[str, Any]]:
    """The rows answered after a drive: its after-drive questionnaires at the drive's latent, the
    block's at the block's mean latent, each through its construct's own latent."""
    out = []
    for name in names:
        q = study.questionnaire(name)
        g = g_block if name in study.after_block and name not in study.after_drive else g_drive
        out += answers(study, q, participant, drive, construct_latent(study, participant, drive, q.construct, g, condition))
    return out
