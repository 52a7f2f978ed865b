"""A study as frozen values: its factors, conditions, drives per block, practice, questionnaires,
pauses, instructions and the virtual cohort's response model (read by :mod:`coop_sim.study.loader`)."""

from __future__ import annotations

from dataclasses import dataclass

from coop_sim.contracts.errors import ScenarioError
from coop_sim.human.participant import STYLES as DRIVER_STYLES
from coop_sim.study.questionnaires import Questionnaire

ORDER_SCHEMES = ("williams", "random")
SCENARIO_ORDERS = ("fixed", "random")
LAYER_LEVELS = ("on", "off")
STUDY_MODES = ("automated", "cooperative")
#: The virtual participants' styles: which cooperative input a virtual participant makes. ``plain``:
#: the scenario's own virtual driver (its committed recording where there is one); the others: a
#: virtual participant of that style (:mod:`coop_sim.human.participant`) with its own draws.
STYLES = ("plain", *DRIVER_STYLES)
#: A cohort's styles where the study names none: every participant style, cycled.
DEFAULT_STYLES = DRIVER_STYLES


@dataclass(frozen=True, slots=True, kw_only=True)
class Condition:
    """One cell of the design: a mode and whether the GUI shows its layers."""

    mode: str
    layers: str = "on"
    label: str = ""
    """How the condition is named in the dataset and the report (``cooperative``, ``cooperative-layers_off``)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Practice:
    scenario: str
    mode: str
    seed: int = 0
    questionnaires: tuple[str, ...] = ()


#: What becomes of a participant's data when the session ends early: ``analyse`` (kept, and the drives
#: done analysed) or ``exclude`` (kept, marked, and left out of the analysis).
DATA_RULES = ("analyse", "exclude")
#: How a session ended: ``complete`` (every stage done), ``declined`` (no consent: no data),
#: ``stopped`` (motion sickness or another stop, by the experimenter or a stop rule), ``withdrawn``
#: (the participant asked to stop), ``excluded`` (the experimenter left the participant out).
OUTCOMES = ("complete", "declined", "stopped", "withdrawn", "excluded")
#: The session's own stages of questionnaires, beside the drives': before the first drive (after
#: consent) and after the last.
STAGES = ("before", "after")


@dataclass(frozen=True, slots=True, kw_only=True)
class StopRule:
    """A score over which the session stops (a motion-sickness rule: the SSQ's total above 100)."""

    questionnaire: str
    score: str
    above: float


@dataclass(frozen=True, slots=True, kw_only=True)
class SessionPlan:
    """The stages around the drives (``[session]``): consent, questionnaires before the first
    drive and after the last, stop rules, and what an early end does with the data."""

    consent: str = ""
    """The consent text the participant must agree to before anything (empty: no consent stage)."""
    consent_file: str = ""
    before: tuple[str, ...] = ()
    """Questionnaires after consent and before the first drive (demographics, a pre-drive SSQ)."""
    after: tuple[str, ...] = ()
    """Questionnaires after the last drive (a post-drive SSQ)."""
    stop_rules: tuple[StopRule, ...] = ()
    withdrawn: str = "exclude"
    """A withdrawn participant's data: one of :data:`DATA_RULES`."""
    stopped: str = "analyse"
    """The data of a session stopped (motion sickness): one of :data:`DATA_RULES`."""


#: The objective measures a hypothesis may name (a drive's summary column, or the lead time of its
#: interventions); :data:`coop_sim.study.analysis.OBJECTIVE` labels them.
OBJECTIVE_MEASURES = ("peak_decel_mps2", "peak_jerk_mps3", "rms_jerk_mps3", "min_ttc_s", "interventions", "lead_time_s")
#: A hypothesis' direction: the contrast's mean above zero, below it, or either (the test's alternative).
DIRECTIONS = ("greater", "less", "two-sided")


@dataclass(frozen=True, slots=True, kw_only=True)
class Hypothesis:
    """A hypothesis declared with the protocol (``[[hypotheses]]``): a measure, a contrast of the
    design and the direction its mean is expected to take, tested one-sided (or two-sided) at
    ``alpha``, Holm-adjusted across the study's declared hypotheses."""

    name: str
    text: str
    measure: str
    """An objective measure (:data:`OBJECTIVE_MEASURES`) or ``QUESTIONNAIRE.SCORE``."""
    contrast: str
    """The contrast's name (:func:`coop_sim.study.statistics.contrasts`)."""
    direction: str
    alpha: float = 0.05


#: The terms a construct's effect may name: the factors' levels against the reference (automated,
#: layers on) and their interaction.
EFFECT_TERMS = ("cooperative", "layers_off", "cooperative_x_layers_off")


@dataclass(frozen=True, slots=True, kw_only=True)
class ResponseModel:
    """How the virtual cohort answers (synthetic data; :mod:`coop_sim.study.responses`).

    A drive's shared latent (positive: a better experience) is ``cooperative_effect`` in a
    cooperative drive, plus ``layers_off_effect`` in a drive without the GUI's layers, minus
    ``decel_weight * (peak_decel - decel_ref)``, plus a control bonus when the participant's press
    was taken, the participant's own offset (normal, ``participant_sd``) and noise (normal,
    ``noise_sd``). Each construct (a questionnaire's ``construct``) has its own latent: the shared
    one plus its ``effects`` (per term of :data:`EFFECT_TERMS`, towards the better pole) and its own
    participant offset and drive noise (normal, ``construct_sd``), clipped to [-1, 1] and mapped onto
    each scale in the scale's direction (its ``polarity``; z = +-1 at 80 % of the way to its ends);
    each item adds its own noise (``item_sd``, in latent units)."""

    cooperative_effect: float = 0.3
    layers_off_effect: float = -0.15
    """Without the layers the driver sees neither the prediction nor that a press was taken."""
    decel_weight_per_mps2: float = 0.15
    decel_ref_mps2: float = 2.0
    control_bonus: float = 0.3
    participant_sd: float = 0.3
    noise_sd: float = 0.15
    item_sd: float = 0.15
    construct_sd: float = 0.15
    effects: tuple[tuple[str, tuple[tuple[str, float], ...]], ...] = ()
    """Per construct, (term, effect) on its latent beyond the shared one, towards its better pole
    (for workload, a positive effect is less workload: a lower NASA-TLX)."""

    def effect(self, construct: str, cooperative: bool, layers_off: bool) -> float:
        terms = dict(dict(self.effects).get(construct, ()))
        on = {"cooperative": cooperative, "layers_off": layers_off, "cooperative_x_layers_off": cooperative and layers_off}
        return sum(v for k, v in terms.items() if on[k])


@dataclass(frozen=True, slots=True, kw_only=True)
class Study:
    name: str
    title: str
    file: str
    file_sha256: str
    conditions: tuple[Condition, ...]
    scenarios: tuple[str, ...]
    variants: tuple[int, ...] | str
    """Seeds each scenario is driven with in every block, or ``"per_participant"`` (participant k drives seed k)."""
    scenario_order: str
    overrides: tuple[str, ...]
    """Scenario overrides for every drive, as ``--set`` gives them (``duration_s=20``)."""
    planner: tuple[str, ...] = ()
    """The study's ``[planner]`` as overrides (``planner.name="..."``, ``planner.<param>=...``) of
    every drive, the practice drive's too: the participant practises with the system under test."""
    repetitions: int
    practice: Practice | None
    order: str
    seed: int
    pause_after_drive_s: float
    pause_after_block_s: float
    after_drive: tuple[str, ...]
    after_block: tuple[str, ...]
    questionnaires: tuple[Questionnaire, ...]
    instructions: tuple[tuple[str, str], ...]
    """``welcome``, ``practice``, ``end`` and one per mode (``automated``, ``cooperative``), as shown."""
    styles: tuple[str, ...]
    responses: ResponseModel
    session: SessionPlan = SessionPlan()
    hypotheses: tuple[Hypothesis, ...] = ()
    driver_layers: str = "off"
    """``[drives] driver_layers``: ``on``, the driver view shows the GUI's layers over its world too,
    in every drive whose layers are on (the practice drive's too); ``off``, the GUI screen only."""

    def questionnaire(self, name: str) -> Questionnaire:
        for q in self.questionnaires:
            if q.name == name:
                return q
        names = ", ".join(q.name for q in self.questionnaires) or "none"
        raise ScenarioError(f"questionnaire {name!r}: study {self.name!r} uses {names}")

    def instruction(self, key: str) -> str:
        return dict(self.instructions).get(key, "")
