"""The virtual cohort answers each construct in its scale's direction, from its own latent, with
the effects per factor the study states (synthetic data: the model's assumptions, stated)."""

from __future__ import annotations

from pathlib import Path
from statistics import mean

import numpy as np
import pytest

from coop_sim.contracts.errors import ScenarioError
from coop_sim.study import loader, responses
from coop_sim.study.model import Condition

REPO = Path(__file__).resolve().parents[2]
EFFECTS = "[response_model.effects.workload]\ncooperative = 0.4\nlayers_off = -0.3\n"


def study(tmp_path: Path, effects: str = EFFECTS):
    f = tmp_path / "s.toml"
    f.write_text(
        f'name = "s"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n[factors]\nmode = ["automated", "cooperative"]\n'
        'layers = ["on", "off"]\n[drives]\nscenarios = ["s2_sports_car"]\n'
        '[questionnaires]\nafter_drive = ["nasa_tlx", "comfort", "jian_trust"]\n'
        f"[response_model]\ncooperative_effect = 0.0\nlayers_off_effect = -0.2\n{effects}"
    )
    return loader.load(f)


def scores(s, name: str, sub: str, condition: Condition, n: int = 60) -> list[float]:
    q = s.questionnaire(name)
    out = []
    for k in range(1, n + 1):
        g = responses.drive_latent(s, k, 1, condition.mode, 2.0, 0, condition.layers)
        rows = responses.drive_answers(s, [name], k, 1, g, g, condition)
        out.append(q.scores({r["item"]: r["position"] for r in rows})[sub])
    return out


def test_nasa_tlx_is_lower_where_the_model_states_less_workload(tmp_path: Path) -> None:
    s = study(tmp_path)
    auto, coop = Condition(mode="automated"), Condition(mode="cooperative")
    tlx_auto, tlx_coop = scores(s, "nasa_tlx", "raw_tlx", auto), scores(s, "nasa_tlx", "raw_tlx", coop)
    # effect 0.4 of the latent's half-range is 0.8 * 50 * 0.4 = 16 points lower on the 0-100 TLX
    assert mean(tlx_auto) - mean(tlx_coop) == pytest.approx(16.0, abs=4.0)
    # comfort has no effect of its own and cooperative_effect is 0: no difference beyond noise
    assert abs(mean(scores(s, "comfort", "comfort", auto)) - mean(scores(s, "comfort", "comfort", coop))) < 0.3


def test_layers_off_moves_every_construct_the_way_its_polarity_says(tmp_path: Path) -> None:
    s = study(tmp_path)
    on, off = Condition(mode="cooperative", layers="on"), Condition(mode="cooperative", layers="off")
    # shared layers_off_effect -0.2 plus workload's own -0.3: worse without the layers, so a higher TLX
    assert mean(scores(s, "nasa_tlx", "raw_tlx", off)) - mean(scores(s, "nasa_tlx", "raw_tlx", on)) == pytest.approx(20.0, abs=4.0)
    # trust (higher = better) only the shared -0.2: lower by 0.8 * 3 * 0.2 = 0.48 on the 1-7 scale
    assert mean(scores(s, "jian_trust", "trust", on)) - mean(scores(s, "jian_trust", "trust", off)) == pytest.approx(0.48, abs=0.2)


def test_constructs_are_distinct_latents(tmp_path: Path) -> None:
    s = study(tmp_path)
    c = Condition(mode="automated")
    comfort, trust = scores(s, "comfort", "comfort", c, 80), scores(s, "jian_trust", "trust", c, 80)
    tlx = scores(s, "nasa_tlx", "raw_tlx", c, 80)
    r = float(np.corrcoef(comfort, trust)[0, 1])
    assert 0.2 < r < 0.95, "they share the drive's experience, and each has its own offset and noise"
    assert float(np.corrcoef(comfort, tlx)[0, 1]) < 0, "workload runs the other way"


def test_an_effect_on_a_construct_no_questionnaire_measures_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"response_model\.effects\.sickness: no questionnaire of the study measures it"):
        study(tmp_path, "[response_model.effects.sickness]\ncooperative = 0.1\n")
    with pytest.raises(ScenarioError, match=r"unknown term"):
        study(tmp_path, "[response_model.effects.workload]\nlayers = 0.1\n")
