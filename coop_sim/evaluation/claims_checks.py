"""The "Done when" lines of issue 23 that are numbers, each read off the runs: met or not, as measured.

The lines are the issue's; the thresholds are its (2, 3, 0.5 and 9 m/s^2, half, 3 s of indicator).
Nothing here is a target the code was tuned to: a line that the runs do not meet says so.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from coop_sim.contracts.columns import Mode
from coop_sim.evaluation.claims_tables import EMERGENCY_MPS2, NOT_RECORDED, Row, cut_before, has, num, other_braking, pressed_before
from coop_sim.evaluation.tables import quartiles

#: The ego's indicator runs this long before its lateral move (s): a cut-in that comes sooner after
#: the prediction first fires leaves no time to move first.
INDICATOR_S = 3.0

Check = tuple[str, str, bool | None]  # (the line, what the runs show, met; None: cannot be read)


def _median(values: Sequence[float]) -> tuple[float, int]:
    _, m, _, n = quartiles(values)
    return m, n


def _f(x: float) -> str:
    return f"{x:.2f}" if math.isfinite(x) else "-"


def _runs(rows: Sequence[Row], family: str, group: str) -> list[Row]:
    return sorted((r for r in rows if r["family"] == family and r["group"] == group), key=lambda r: r["seed"])


def s1_checks(rows: Sequence[Row]) -> list[Check]:
    s1 = _runs(rows, "s1_truck_overtake", "automated")
    eligible = [
        r
        for r in s1
        if r.get("fires_t_s") is not None and r.get("cut_in_t_s") is not None and r["cut_in_t_s"] - r["fires_t_s"] >= INDICATOR_S
    ]
    late = [r["seed"] for r in eligible if not cut_before(r, "lane_change_minus_cut_in_s")]
    above = [r["seed"] for r in s1 if num(r["peak_decel_mps2"]) > 1.0]
    peak = max((num(r["peak_decel_mps2"]) for r in s1), default=math.nan)
    return [
        (
            f"s1 automated: lateral move before the cut-in in every variant whose cut-in leaves {INDICATOR_S:g} s of indicator after the "
            "prediction could first fire (P >= 0.5)",
            f"{len(eligible) - len(late)} of {len(eligible)} such variants (of {len(s1)} runs)"
            + (f"; not in seeds {late}" if late else ""),
            not late if s1 else None,
        ),
        (
            "s1 automated: no braking above 1 m/s^2",
            f"{len(above)} of {len(s1)} runs above (max {_f(peak)} m/s^2)" + (f": seeds {above}" if above else ""),
            not above if s1 else None,
        ),
    ]


def _pressers(styles: Sequence[Row], family: str) -> list[Row]:
    """The runs of every style in which the participant pressed the vehicle that cut in before it moved."""
    return [r for r in styles if r["family"] == family and r["mode"] == Mode.COOPERATIVE and pressed_before(r)]


def s2_checks(rows: Sequence[Row], styles: Sequence[Row]) -> list[Check]:
    auto = _runs(rows, "s2_sports_car", "automated")
    m, n = _median([num(r["peak_decel_mps2"]) for r in auto])
    at9 = [r["seed"] for r in auto if num(r["peak_decel_mps2"]) >= EMERGENCY_MPS2]
    ticks = [r["seed"] for r in auto if (r.get("emergency_ticks") or 0) > 0]
    need = {r["seed"]: num(r.get("peak_need_decel_mps2")) for r in auto}
    unneeded = sorted(s for s in set(at9) | set(ticks) if not need[s] >= 9.0)
    recorded = has(auto, "peak_need_decel_mps2")
    stepped = f"{len(at9)} of {len(auto)} runs peak at 9 m/s^2, {len(ticks)} have a tick of the emergency braking (seeds {ticks})"
    out: list[Check] = [
        ("s2 automated: median >= 2 m/s^2", f"median {_f(m)} m/s^2 (n = {n})", m >= 2.0 if n else None),
        (
            "s2 automated: no run at the 9 m/s^2 step unless the need is that high",
            f"{stepped}; of these runs {len(unneeded)} with a need below 9 m/s^2" + (f" (seeds {unneeded})" if unneeded else "")
            if recorded
            else f"{stepped}; the need: {NOT_RECORDED}",
            (not unneeded) if recorded or not (at9 or ticks) else None,
        ),
    ]
    if not has(styles, "selected_cut_in_vehicle"):
        out.append(
            (
                "s2 cooperative (styles that press the sports car before it moves): median <= 0.5 m/s^2",
                f"which vehicle was selected: {NOT_RECORDED}",
                None,
            )
        )
        return out
    pressers = _pressers(styles, "s2_sports_car")
    m, n = _median([num(r["peak_decel_mps2"]) for r in pressers])
    by_style = ", ".join(f"{s} {sum(1 for r in pressers if r['group'] == s)}" for s in dict.fromkeys(r["group"] for r in styles))
    out.append(
        (
            "s2 cooperative (styles that press the sports car before it moves): median <= 0.5 m/s^2",
            f"median {_f(m)} m/s^2 over the {n} runs that pressed it before it moved ({by_style})",
            m <= 0.5 if n else None,
        )
    )
    return out


def s3_checks(rows: Sequence[Row], styles: Sequence[Row]) -> list[Check]:
    auto = {r["seed"]: r for r in _runs(rows, "s3_ramp_merge", "automated")}
    out: list[Check] = []
    if has(list(auto.values()), "peak_need_decel_mps2"):
        needy = [r for r in auto.values() if num(r.get("peak_need_decel_mps2")) >= 3.0]
        m, n = _median([num(r["peak_decel_mps2"]) for r in needy])
        m_all, n_all = _median([num(r["peak_decel_mps2"]) for r in auto.values()])
        top = max((num(r.get("peak_need_decel_mps2")) for r in auto.values()), default=math.nan)
        out.append(
            (
                "s3 automated: median >= 3 m/s^2 where the need is >= 3",
                (
                    f"median {_f(m)} m/s^2 over the {n} of {len(auto)} runs with a need >= 3"
                    if n
                    else f"no run has a need >= 3 (largest {_f(top)} m/s^2)"
                )
                + f"; over all runs median {_f(m_all)} m/s^2 (n = {n_all})",
                m >= 3.0 if n else None,
            )
        )
    else:
        out.append(("s3 automated: median >= 3 m/s^2 where the need is >= 3", f"the need: {NOT_RECORDED}", None))
    if not has(styles, "selected_cut_in_vehicle"):
        out.append(
            (
                "s3 cooperative: <= half of automated in each paired seed of those styles",
                f"which vehicle was selected: {NOT_RECORDED}",
                None,
            )
        )
        return out
    pairs = [(r, auto[r["seed"]]) for r in _pressers(styles, "s3_ramp_merge") if r["seed"] in auto]
    over = sorted({(r["group"], r["seed"]) for r, a in pairs if not num(r["peak_decel_mps2"]) <= 0.5 * num(a["peak_decel_mps2"])})
    out.append(
        (
            "s3 cooperative: <= half of automated in each paired seed of those styles (pressing the van before it moves)",
            f"{len(pairs) - len(over)} of {len(pairs)} pairs"
            + (
                "; not in "
                + "; ".join(f"{style}: seeds {[sd for st, sd in over if st == style]}" for style in dict.fromkeys(st for st, _ in over))
                if over
                else ""
            ),
            not over if pairs else None,
        )
    )
    return out


def others_check(rows: Sequence[Row]) -> Check:
    line = (
        "No vehicle other than the one in genuine conflict (the one that cut in) brakes beyond SUMO's normal deceleration in any paper run"
    )
    if all(r.get("others_braking") is None for r in rows):
        return line, f"SUMO's emergency braking: {NOT_RECORDED}", None
    bad = [(r["scenario"], r["mode"], r["seed"], v, d) for r in rows for v, d, _ in other_braking(r) or []]
    shown = "; ".join(f"{sc}/{m}/{s}: {v} {_f(d)} m/s^2" for sc, m, s, v, d in bad[:8]) + (" ..." if len(bad) > 8 else "")
    return line, f"{len(bad)} episodes in {len({b[:3] for b in bad})} of {len(rows)} runs" + (f" ({shown})" if bad else ""), not bad


def table(rows: Sequence[Row], styles: Sequence[Row], every_run: Sequence[Row], non_finite: tuple[int, int] | None) -> str:
    """The lines as a table: the line, what the runs show, and whether that meets it."""
    checks = [*s1_checks(rows), *s2_checks(rows, styles), *s3_checks(rows, styles), others_check(every_run)]
    if non_finite is not None:
        bad, files = non_finite
        checks.append(
            (
                "Zero NaN or inf in any result column",
                f"{bad} NaN or infinite values in the float columns of the {files} files of the dataset",
                bad == 0,
            )
        )
    verdict = {True: "met", False: "**not met**", None: "cannot be read from these runs"}
    out = ["| line (issue 23, Done when) | measured | |", "| --- | --- | --- |"]
    out += [f"| {line} | {measured} | {verdict[ok]} |" for line, measured, ok in checks]
    return "\n".join(out)
