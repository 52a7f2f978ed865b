"""The within-subject statistics of a study report: the contrasts a design calls for, the tests
of one contrast's per-participant values (scipy.stats), Holm's adjustment across a family
(statsmodels' ``multipletests``), the 2 x 2's repeated-measures ANOVA (statsmodels' ``AnovaRM``),
the power of a paired t-test (``TTestPower``) and a linear mixed model (``MixedLM``).

With one factor, each condition minus the reference (the study's first); with the 2 x 2 of mode x
layers, the two main effects (each level's mean over the other factor's levels), the interaction
(the mode effect without the layers minus the mode effect with them) and the simple effects of
mode. Each effect of the 2 x 2 has one degree of freedom, so the ANOVA's F(1, n - 1) of it is the
square of its contrast's paired t (the tests check that the two agree).

This module is the study's one adapter of scipy, statsmodels and pandas (``AnovaRM`` takes a
DataFrame); statsmodels and pandas are imported where they are used, so the commands that never
analyse do not load them.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy import special, stats

from coop_sim.study.model import Study


@dataclass(frozen=True, slots=True)
class Contrast:
    """A within-subject contrast: a participant's value is sum(weight * their mean in the condition)."""

    name: str
    """What it is: ``cooperative - automated``, ``main effect of mode (cooperative - automated)``, ``interaction mode x layers``."""
    effect: str
    """The ANOVA's effect it tests (``mode``, ``layers``, ``mode x layers``), or ``""`` outside a factorial design."""
    weights: tuple[tuple[str, float], ...]
    reference: str
    other: str


@dataclass(frozen=True, slots=True)
class PairedTest:
    t: float
    df: int
    p: float
    dz: float
    dz_low: float
    dz_high: float
    """dz's 95 % interval: the noncentral t's, divided by sqrt(n) (the t of the mean is
    dz sqrt(n), noncentral t with n - 1 df and noncentrality delta sqrt(n))."""
    wilcoxon_p: float
    p_holm: float = math.nan
    """Holm-adjusted across the family (the contrasts of one table)."""


#: The 2 x 2's effects as the report names them, by statsmodels' ``AnovaRM`` row names.
ANOVA_EFFECTS = {"mode": "mode", "layers": "layers", "mode:layers": "mode x layers"}


@dataclass(frozen=True, slots=True)
class AnovaEffect:
    """One effect of a repeated-measures ANOVA (statsmodels' ``AnovaRM``)."""

    effect: str
    """``mode``, ``layers`` or ``mode x layers``."""
    f: float
    df_num: float
    df_den: float
    p: float
    n: int
    """Participants with a value in every cell (``AnovaRM`` needs a balanced design)."""
    p_holm: float = math.nan

    @property
    def partial_eta2(self) -> float:
        """SS_effect / (SS_effect + SS_error) = F df1 / (F df1 + df2)."""
        return self.f * self.df_num / (self.f * self.df_num + self.df_den)


def factorial(study: Study) -> bool:
    """Whether the design is the 2 x 2 of mode x layers (both factors with two levels)."""
    return len({c.mode for c in study.conditions}) == 2 and len({c.layers for c in study.conditions}) == 2


def contrasts(study: Study) -> list[Contrast]:
    """The contrasts the design calls for (see the module's docstring)."""
    labels = [c.label for c in study.conditions]
    if not factorial(study):
        return [Contrast(f"{o} - {labels[0]}", "", ((o, 1.0), (labels[0], -1.0)), labels[0], o) for o in labels[1:]]
    cell = {(c.mode, c.layers): c.label for c in study.conditions}
    a, c, on, off = "automated", "cooperative", "on", "off"
    return [
        Contrast("main effect of mode: cooperative - automated (mean over layers)", "mode",
                 ((cell[c, on], 0.5), (cell[c, off], 0.5), (cell[a, on], -0.5), (cell[a, off], -0.5)), "automated", "cooperative"),
        Contrast("main effect of layers: off - on (mean over modes)", "layers",
                 ((cell[a, off], 0.5), (cell[c, off], 0.5), (cell[a, on], -0.5), (cell[c, on], -0.5)), "layers on", "layers off"),
        Contrast("interaction mode x layers: (cooperative - automated) with layers off minus with layers on", "mode x layers",
                 ((cell[c, off], 1.0), (cell[a, off], -1.0), (cell[c, on], -1.0), (cell[a, on], 1.0)), "", ""),
        *(Contrast(f"simple effect of mode with layers {lay}: {cell[c, lay]} - {cell[a, lay]}", "",
                   ((cell[c, lay], 1.0), (cell[a, lay], -1.0)), cell[a, lay], cell[c, lay]) for lay in (on, off)),
    ]  # fmt: skip


def paired_test(d: Iterable[float], alternative: str = "two-sided") -> PairedTest | None:
    """The tests of one contrast's per-participant values ``d`` (None for fewer than two or no
    spread); ``alternative`` ``greater`` or ``less`` makes the t and Wilcoxon tests one-sided."""
    x = np.asarray([v for v in d if math.isfinite(v)], dtype=float)
    if x.size < 2 or float(x.std(ddof=1)) == 0.0:
        return None
    res = stats.ttest_1samp(x, 0.0, alternative=alternative)
    n, dz = int(x.size), float(x.mean() / x.std(ddof=1))
    # the noncentralities at which the observed t is the 97.5th and the 2.5th percentile
    low, high = (float(v) / math.sqrt(n) for v in special.nctdtrinc(n - 1, [0.975, 0.025], dz * math.sqrt(n)))
    try:
        w = float(stats.wilcoxon(x, alternative=alternative).pvalue)
    except ValueError:  # every value zero
        w = math.nan
    return PairedTest(float(res.statistic), n - 1, float(res.pvalue), dz, low, high, w)


def rm_anova(cells: dict[str, dict[tuple[str, str], float]]) -> list[AnovaEffect]:
    """The mode x layers repeated-measures ANOVA of participant -> (mode, layers) -> their mean in
    that cell (``statsmodels.stats.anova.AnovaRM``), of the participants with every cell; no rows
    for fewer than two such participants."""
    import pandas as pd
    from statsmodels.stats.anova import AnovaRM

    levels = {cell for cs in cells.values() for cell in cs}
    full = {p: cs for p, cs in cells.items() if levels and levels <= cs.keys()}
    if len(full) < 2:
        return []
    frame = pd.DataFrame([{"participant": p, "mode": m, "layers": lay, "value": v} for p, cs in full.items() for (m, lay), v in cs.items()])
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        # an effect that does not vary divides zero by zero: its row is NaN, and the report leaves
        # it out (its contrast has no test either)
        warnings.simplefilter("ignore", RuntimeWarning)
        table = AnovaRM(frame, "value", "participant", within=["mode", "layers"]).fit().anova_table
    return [
        AnovaEffect(ANOVA_EFFECTS[name], float(r["F Value"]), float(r["Num DF"]), float(r["Den DF"]), float(r["Pr > F"]), len(full))
        for name, r in table.iterrows()
    ]


@dataclass(frozen=True, slots=True)
class MixedTerm:
    """A fixed effect of a linear mixed model: its estimate with its Wald test and 95 % interval."""

    name: str
    estimate: float
    se: float
    z: float
    p: float
    low: float
    high: float


@dataclass(frozen=True, slots=True)
class MixedFit:
    """A linear mixed model with a random intercept per group (statsmodels' ``MixedLM``, REML)."""

    terms: tuple[MixedTerm, ...]
    """The intercept, then the predictors, in their order."""
    group_var: float
    """The random intercept's variance (between participants)."""
    residual_var: float
    n_obs: int
    n_groups: int
    converged: bool
    warnings: tuple[str, ...]
    """What statsmodels warned while fitting (a variance on the boundary, no convergence)."""


def mixed_model(y: list[float], predictors: dict[str, list[float]], groups: list[str]) -> MixedFit | str:
    """``y ~ 1 + predictors + (1 | group)`` by ``statsmodels.regression.mixed_linear_model.MixedLM``
    (REML), or why it cannot be fitted: fewer than two groups, no more observations than parameters
    plus one, or predictors that are not linearly independent of each other and the intercept."""
    import pandas as pd
    from statsmodels.regression.mixed_linear_model import MixedLM

    names = ["intercept", *predictors]
    exog = pd.DataFrame({"intercept": np.ones(len(y)), **{k: np.asarray(v, dtype=float) for k, v in predictors.items()}})[names]
    if len(set(groups)) < 2:
        return f"{len(set(groups))} participant(s): a random intercept needs two or more"
    if len(y) <= len(names) + 1:
        return f"{len(y)} drives for {len(names)} fixed effects and two variances: too few"
    if np.linalg.matrix_rank(exog.to_numpy()) < len(names):
        return "the predictors are not linearly independent in these drives (one is constant, or a sum of others)"
    with warnings.catch_warnings(record=True) as caught, np.errstate(invalid="ignore"):
        # what statsmodels warns (a variance on the boundary, a Hessian not positive definite: its
        # standard errors NaN) is kept with the fit, for the report to say
        warnings.simplefilter("always")
        fit = MixedLM(np.asarray(y, dtype=float), exog, groups=np.asarray(groups)).fit(reml=True)
        ci = fit.conf_int(alpha=0.05)
        terms = tuple(
            MixedTerm(n, float(fit.fe_params[n]), float(fit.bse_fe[n]), float(fit.tvalues[n]), float(fit.pvalues[n]),
                      float(ci.loc[n, 0]), float(ci.loc[n, 1]))
            for n in names
        )  # fmt: skip
    said = tuple(dict.fromkeys(str(w.message).strip().splitlines()[0].rstrip(".") for w in caught))
    return MixedFit(terms, float(fit.cov_re.iloc[0, 0]), float(fit.scale), len(y), len(set(groups)), bool(fit.converged), said)


#: The power table's test: a two-sided paired t-test at this alpha, for this power.
POWER_ALPHA, POWER = 0.05, 0.80


def participants_needed(dz: float) -> int | None:
    """The fewest participants (at least 2) whose two-sided paired t-test has :data:`POWER` at
    :data:`POWER_ALPHA` for an effect of size ``dz``: statsmodels' ``TTestPower`` (the noncentral t)
    at whole numbers of participants, from its solver's answer; None when dz is 0 or undefined."""
    from statsmodels.stats.power import TTestPower

    if not math.isfinite(dz) or dz == 0:
        return None
    t, es = TTestPower(), abs(dz)

    def power(n: int) -> float:
        p = t.power(effect_size=es, nobs=n, alpha=POWER_ALPHA, alternative="two-sided")
        # for a large dz scipy's noncentral t gives NaN for the lower tail, which adds nothing:
        # the upper tail alone is then the power
        return float(p) if math.isfinite(p) else float(t.power(effect_size=es, nobs=n, alpha=POWER_ALPHA / 2, alternative="larger"))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the solver's ConvergenceWarning near n = 2; the search below decides
        guess = t.solve_power(effect_size=es, alpha=POWER_ALPHA, power=POWER, alternative="two-sided")
    n = max(2, math.ceil(guess)) if math.isfinite(guess) else 2
    while power(n) < POWER:
        n += 1
    while n > 2 and power(n - 1) >= POWER:
        n -= 1
    return n


def holm(ps: list[float]) -> list[float]:
    """Holm's step-down adjustment of ``ps`` (``statsmodels.stats.multitest.multipletests``,
    ``method="holm"``); a NaN (an untested contrast) is left out of the family and stays NaN."""
    from statsmodels.stats.multitest import multipletests

    tested = [i for i, p in enumerate(ps) if math.isfinite(p)]
    out = [math.nan] * len(ps)
    if tested:
        adjusted = multipletests([ps[i] for i in tested], method="holm")[1]
        for i, p in zip(tested, adjusted, strict=True):
            out[i] = float(p)
    return out
