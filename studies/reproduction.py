r"""The reproduction report (``docs/reproduction.md``): the study's claims, what the engine gives, verdicts.

    python -m studies.reproduction --out docs/reproduction.md

reads only stored results (nothing is simulated) and writes one row per claim of the study
(/work/shared/SPEC.md section 1, held here as data: :data:`CLAIMS`):

- ``results/fidelity/results.csv`` and ``series/`` (the fidelity ladder, :mod:`studies.ladder`),
  read at a rung's time with :func:`studies.rungs.rung_values`;
- ``results/campaign/<name>/`` (the study's campaign, :mod:`studies.campaign`): ``fast-1s``,
  ``fast-8s`` and, once it exists, ``default-2s`` (the default preset ``fast-dt25``, 2 s);
- ``results/bench/tasks/GivenBuilding-v0/held-out/`` (No-ring and Ring on the held-out beds
  100-105 of the default preset, :mod:`studies.method_comparison`).

Every claim lists its sources (:data:`SOURCES`) closest to the study first: the study's box and
bed, then its shaking time, then its stiffness. Each source that has stored rows gives one
*line*: preset, bed preparation, shaking time, number of beds, the number with its 95 %
interval (Student t over beds, :func:`agents.stats.interval`; differences between designs
paired on shared beds, :func:`studies.ladder_stats.contrast` and
:func:`agents.stats.paired_difference`, or Welch's where the two designs' rows of a seed
started from other grains), and a verdict. A source without rows gives a line "not measured"
that names the run which would measure it.

Verdict rules (mechanical; :func:`value_verdict`, :func:`order_verdict`, :func:`alike_verdict`,
:func:`at_most_verdict`, :func:`combine`):

- a *value* claim (the study's figure, e.g. "around 10 deg"): **reproduced** when the figure lies
  in the engine's 95 % interval, **not reproduced** when it lies outside;
- an *order* claim (one design more than another, a difference of a sign): **reproduced** when
  the difference's interval excludes 0 on the study's side, **partly** when its mean is on the
  study's side but the interval includes 0, **not reproduced** when its mean is on the other
  side (resolved or not);
- an *alike* claim ("no difference"): the study's figure is a difference of 0, so **reproduced**
  when 0 lies in the interval, **not reproduced** when the difference is resolved;
- an *at most* claim ("not more tilted"): **reproduced** unless the difference is resolved
  above 0, then **not reproduced**;
- **not measured**: no stored rows, or fewer than 2 beds (no interval);
- a line made of parts (one per Gamma, per design or per pair) combines them: reproduced when
  every part is, not reproduced when every part is not, partly otherwise; a line that lacks
  some of the claim's parts (a Gamma it did not run) is at most partly;
- a claim's verdict combines its measured lines the same way: reproduced when every run
  reproduces it, not reproduced when none does, partly otherwise (it holds on some runs only);
  the page says when a verdict rests on one run. A claim that needs a run not yet stored (the
  floor's drive) is not measured until it is.

Signed or absolute (the study does not say which its run averages are): the Fig. 7 rows show the
mean over beds of max |theta| (their verdict) and of the signed theta at the end with the
number of beds whose final lean is counterclockwise (theta > 0: angles are counterclockwise
positive with x to the right and z up, :mod:`dem.observe`); the row "signed or absolute" judges
the study's two figures under three readings (max |theta|, |theta| at the end, signed theta at
the end) and keeps the best one.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import re
from collections import defaultdict
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.stats import fmt_interval, interval, paired_difference, welch_difference
from shake_env.reward import TOPPLED_TILT_DEG as TOPPLED_DEG

from .ladder import row_drive, series_file
from .ladder_stats import contrast, other_beds, paired_differences, rectification_summary
from .rungs import bed_id, loss, read_times, rung_values

ROOT = Path(__file__).resolve().parents[1]
"""The repository root: the stored results are read from ``<root>/results``."""

COMMAND = "python -m studies.reproduction --out docs/reproduction.md"

REPRODUCED, PARTLY, NOT_REPRODUCED, NOT_MEASURED = "reproduced", "partly", "not reproduced", "not measured"
VERDICTS = (REPRODUCED, PARTLY, NOT_REPRODUCED, NOT_MEASURED)
"""The allowed verdicts, best first."""

STUDY_GAMMAS = (0.16, 0.25, 0.5, 1.0, 1.25, 1.5)
"""The study's Gamma values (:data:`studies.campaign.STUDY_GAMMAS`)."""

CAMPAIGN_LABELS = {"No-ring": "no-ring", "Ring": "ring", "Ring AR1": "ring-ar1",
                   "No-ring tall": "no-ring-tall"}
"""The campaign's body labels, as the ladder names the same designs."""

HELD_OUT_LABELS = {"ref-no_ring": "no-ring", "ref-ring": "ring"}
"""The bench's held-out reference candidates, as the ladder names them."""

DESIGN_NAMES = {"no-ring": "No-ring", "ring": "Ring", "ring-ar1": "Ring AR1", "no-ring-tall": "No-ring tall"}


# ------------------------------------------------------------------------------ verdict rules
def _finite(*xs: float) -> bool:
    return all(x is not None and math.isfinite(x) for x in xs)


def value_verdict(figure: float, m: float, lo: float, hi: float) -> str:
    """The study's ``figure`` against the engine's mean ``m`` and 95 % interval ``[lo, hi]``."""
    if not _finite(m, lo, hi):
        return NOT_MEASURED
    return REPRODUCED if lo <= figure <= hi else NOT_REPRODUCED


def order_verdict(direction: int, m: float, lo: float, hi: float) -> str:
    """A difference the study says is of sign ``direction`` (+1 or -1), against its interval."""
    if not _finite(m, lo, hi):
        return NOT_MEASURED
    if direction * lo > 0 and direction * hi > 0:
        return REPRODUCED
    return PARTLY if direction * m > 0 else NOT_REPRODUCED


def alike_verdict(m: float, lo: float, hi: float) -> str:
    """A difference the study says is none: the value rule with the figure 0."""
    return value_verdict(0.0, m, lo, hi)


def at_most_verdict(m: float, lo: float, hi: float) -> str:
    """A difference the study says is not above 0: reproduced unless resolved above 0."""
    if not _finite(m, lo, hi):
        return NOT_MEASURED
    return NOT_REPRODUCED if lo > 0 else REPRODUCED


def combine(verdicts: Iterable[str], complete: bool = True) -> str:
    """Several verdicts (parts of a line, or lines of a claim) as one.

    Not measured ones are left out; none left: not measured. All reproduced: reproduced; all
    not reproduced: not reproduced; else partly. With ``complete`` False (parts missing)
    reproduced becomes partly.
    """
    got = [v for v in verdicts if v != NOT_MEASURED]
    if not got:
        return NOT_MEASURED
    if all(v == REPRODUCED for v in got):
        return REPRODUCED if complete else PARTLY
    if all(v == NOT_REPRODUCED for v in got):
        return NOT_REPRODUCED
    return PARTLY


# ------------------------------------------------------------------------------ sources
@dataclass(frozen=True)
class Source:
    """Where a line's numbers come from: a ladder rung, a campaign folder read at a time, held-out beds.

    Attributes:
        key: the table key (``<run>@<t>s``, ``campaign/<folder>@<t>s``, ``held-out/<task>``).
        kind: ``ladder``, ``campaign`` or ``held-out``.
        name: the ladder run, campaign folder or bench task.
        t: shaking time (s) at which it is read.
        preset: the preset and box, in words.
        bed: how its beds were prepared.
        link: where its stored results are, relative to ``docs/``.
        fill: the command that would store its rows.
    """

    key: str
    kind: str
    name: str
    t: float
    preset: str
    bed: str
    link: str
    fill: str


_FAST = "`fast` (k_n 1.2e4 N/m, t_c/50), 12 cm box, ~5 cm bed"
_DEFAULT = "`fast-dt25` (the default: `fast` at t_c/25), 12 cm box, ~5 cm bed"
_SPEC_BED = "`fast`'s contacts (k_n 1.2e4 N/m) in the study's box and bed (30 cm, 4000 grains, ~8 cm)"
_FAST_OWN = "`fast`'s own deposits, settled to 1e-7 J"
_KEPT = "`fast`'s deposits re-settled, contact history kept"
_LADDER_LINK = "../results/fidelity/report.md"
_CAMPAIGN_FILL = ("python examples/campaign.py --preset fast-dt25 --workers 2 --duration 2 "
                  "--seeds 0 1 2 3 4 5 6 7 8 9 10 11 --out results/campaign/default-2s")


def _ladder(run: str, t: float, preset: str, bed: str) -> Source:
    return Source(f"{run}@{t:g}s", "ladder", run, t, preset, bed, _LADDER_LINK,
                  f"shake-env fidelity run --runs {run} --out results/fidelity --workers 2")


def _campaign(folder: str, t: float, preset: str, bed: str, fill: str) -> Source:
    return Source(f"campaign/{folder}@{t:g}s", "campaign", folder, t, preset, bed,
                  f"../results/campaign/{folder}/summary.md", fill)


_SOURCE_LIST = (
    _ladder("corner-rest", 8.0, _SPEC_BED, "deposited, settled on to rest (1e-12 J per grain)"),
    _ladder("corner", 8.0, _SPEC_BED, "deposited, settled to 1e-7 J"),
    _ladder("strict-8s", 8.0, "k_n 4e6 N/m (`strict`), 12 cm box, ~5 cm bed", _KEPT),
    _ladder("fast-kept-8s", 8.0, _FAST, _KEPT),
    _ladder("fast-4s", 4.0, _FAST, _FAST_OWN),
    _ladder("paper-2s", 1.0, "the study's contacts and step (`paper`: k_n 1.2e7 N/m, t_c/50) in the study's "
            "box and bed", "the study's bed re-settled, contact history kept"),
    _ladder("corner-rest", 1.0, _SPEC_BED, "deposited, settled on to rest (1e-12 J per grain)"),
    _ladder("corner", 1.0, _SPEC_BED, "deposited, settled to 1e-7 J"),
    _ladder("strict-8s", 1.0, "k_n 4e6 N/m (`strict`), 12 cm box, ~5 cm bed", _KEPT),
    _ladder("dt-25-kept-2s", 1.0, _DEFAULT, _KEPT),
    _ladder("fast-1s", 1.0, _FAST, _FAST_OWN),
    _ladder("dt-25-kept-2s", 2.0, _DEFAULT + "; side walls and floor driven together", _KEPT),
    _ladder("side-walls-2s", 2.0, _DEFAULT + "; side walls driven, floor at rest",
            "as `dt-25-kept-2s` (the same beds)"),
    _campaign("default-2s", 2.0, _DEFAULT, _KEPT, _CAMPAIGN_FILL),
    _campaign("fast-1s", 1.0, _FAST, _FAST_OWN,
              "python examples/campaign.py --preset fast --workers 2 --out results/campaign/fast-1s"),
    _campaign("fast-8s", 8.0, _FAST, _FAST_OWN,
              "python examples/campaign.py --preset fast --workers 2 --gammas 1.0 --bodies no_ring ring "
              "--duration 8 --out results/campaign/fast-8s"),
    Source("held-out/GivenBuilding-v0", "held-out", "GivenBuilding-v0", 1.0, _DEFAULT,
           "held-out beds 100-105 (" + _KEPT + ")", "../results/bench/tasks/GivenBuilding-v0/bench.md",
           "python -m studies.method_comparison --task GivenBuilding-v0"),
)
SOURCES: dict[str, Source] = {s.key: s for s in _SOURCE_LIST}
"""Every source a claim can read, by key."""


# ------------------------------------------------------------------------------ claims
@dataclass(frozen=True)
class Claim:
    """One claim of the study (SPEC section 1) and how the engine's number is formed.

    Attributes:
        key: short name.
        figure_ref: the study's figure.
        text: the claim, in the study's substance.
        figure: the study's figure or statement the engine is judged on.
        measure: what the engine's number is, in words.
        kind: which measurement (:data:`MEASURES`).
        sources: keys of :data:`SOURCES`, closest to the study first.
        gammas: the Gamma values the claim speaks of.
        params: the measurement's parameters.
        requires: sources without which the claim is not measured.
    """

    key: str
    figure_ref: str
    text: str
    figure: str
    measure: str
    kind: str
    sources: tuple[str, ...]
    gammas: tuple[float, ...] = (1.0,)
    params: dict[str, Any] = field(default_factory=dict)
    requires: tuple[str, ...] = ()


_AT_8S = ("corner-rest@8s", "corner@8s", "strict-8s@8s", "fast-kept-8s@8s", "campaign/fast-8s@8s")
_FIRST_SECOND = ("paper-2s@1s", "corner-rest@1s", "corner@1s", "strict-8s@1s", "dt-25-kept-2s@1s",
                 "fast-1s@1s")
_ALL_GAMMAS = ("campaign/default-2s@2s", "campaign/fast-1s@1s", "fast-4s@4s")

CLAIMS: tuple[Claim, ...] = (
    Claim("fig7-no-ring-tilt", "Fig. 7",
          "At Γ = 1 over 8 s (mean of six runs) the flat No-ring's tilting angle stays around 10 deg.",
          "about 10 deg", "No-ring: mean over beds of max |θ| by 8 s (toppled: 90 deg), Γ = 1",
          "tilt-value", _AT_8S, params={"design": "no-ring", "figure": 10.0}),
    Claim("fig7-ring-tilt", "Fig. 7",
          "At Γ = 1 over 8 s the Ring tilts fast, reaching an angle around 50 deg.",
          "about 50 deg", "Ring: mean over beds of max |θ| by 8 s (toppled: 90 deg), Γ = 1",
          "tilt-value", _AT_8S, params={"design": "ring", "figure": 50.0}),
    Claim("fig7-sinks-alike", "Fig. 7",
          "At Γ = 1 over 8 s the sinking depths of the No-ring and the Ring show no major difference.",
          "no difference (0 mm)", "Ring - No-ring sink at 8 s (mm), paired on shared beds, Γ = 1",
          "sink-alike", _AT_8S),
    Claim("fig8-sinks-alike", "Fig. 8",
          "No significant difference in final sink between the No-ring and the Ring at any Γ.",
          "no difference at each of Γ 0.16-1.5", "Ring - No-ring final sink (mm) per Γ, paired",
          "sink-alike", (*_ALL_GAMMAS, "campaign/fast-8s@8s"), gammas=STUDY_GAMMAS),
    Claim("fig9-ring-more", "Fig. 9",
          "Maximum tilt vs Γ (0.16-1.5): the Ring tilts more than the No-ring at every Γ.",
          "Ring > No-ring at each of Γ 0.16-1.5", "Ring - No-ring max |θ| (deg) per Γ, paired",
          "ring-more", (*_ALL_GAMMAS, "corner-rest@8s", "campaign/fast-8s@8s", "held-out/GivenBuilding-v0"),
          gammas=STUDY_GAMMAS),
    Claim("fig9-closer-at-1.5", "Fig. 9",
          "At Γ = 1.5 the No-ring's maximum tilt comes closer to the Ring's.",
          "Ring - No-ring gap smaller at Γ 1.5 (than at Γ 1)",
          "per bed, (Ring - No-ring max |θ|) at Γ 1.5 minus the same at Γ 1 (deg)",
          "closer", _ALL_GAMMAS, gammas=(1.0, 1.5)),
    Claim("fig10-counterclockwise", "Fig. 10",
          "Γ = 1: both bodies rotate counterclockwise in the first half-oscillation (the bed first "
          "moves left to right).",
          "θ rises (counterclockwise) for both",
          "θ(T_r + 1/(2f)) - θ(T_r) (deg): the first half-period at full amplitude, after the "
          "one-period ramp, while the walls move right and back (x_w >= 0); per design over beds",
          "counterclockwise", _FIRST_SECOND),
    Claim("fig10-rectification", "Fig. 10",
          "In the second half-oscillation the forces on the Ring's leg keep it from rotating back; the "
          "flat body turns back what it rotated (it rectifies) and the Ring's remainders accumulate.",
          "Ring turns back less than the No-ring",
          "Ring - No-ring rectified fraction over the first second (the share of each period's rotation "
          "turned back, docs/physics.md section 6), paired",
          "rectification", _FIRST_SECOND),
    Claim("fig10-torques-alike", "Fig. 10",
          "In the first second at Γ = 1 the torques about the centre of mass of the two bodies are very "
          "similar.",
          "no difference (0)", "Ring - No-ring rms torque about the centre of mass over the first second "
          "(µN m), paired", "torque-alike", _FIRST_SECOND),
    Claim("ar-legs-more-tilted", "Aspect ratio",
          "In each aspect-ratio pair (AR 1: Ring AR1 and No-ring; AR 1.1125: Ring and No-ring tall) the body "
          "with legs ends more tilted than the flat one, except at the smallest Γ.",
          "legs > flat at Γ 0.25-1.5; not more at Γ 0.16",
          "legs - flat |θ| at the end (deg) per pair and Γ, paired",
          "legs-more", _ALL_GAMMAS, gammas=STUDY_GAMMAS),
    Claim("ar-ring-matters-less", "Aspect ratio",
          "A ring matters less as the aspect ratio grows.",
          "(Ring - No-ring tall) < (Ring AR1 - No-ring)",
          "per bed, mean over the Γs run of (Ring - No-ring tall) - (Ring AR1 - No-ring) |θ| at the "
          "end (deg)", "ring-less", _ALL_GAMMAS),
    Claim("taller-tilts-more", "Study's summary",
          "Taller bodies tilt more.",
          "AR 1.1125 > AR 1, with legs and without",
          "per bed, mean over the Γs run of max |θ| (deg): No-ring tall - No-ring and "
          "Ring - Ring AR1",
          "taller", _ALL_GAMMAS),
    Claim("unsaid-signed-or-absolute", "Not stated",
          "The study does not say whether its run averages are of signed or absolute angles.",
          "Fig. 7's 10 and 50 deg under at least one reading",
          "the mean over beds, Γ = 1, 8 s, under each reading: max |θ|, |θ| at the end, θ at the end "
          "(signed); the best reading's verdict", "readings", _AT_8S),
    Claim("unsaid-floor", "Not stated",
          "The study does not say whether the floor moves with the side walls (\"oscillations ... applied to "
          "the walls of the cell\").",
          "Fig. 9's order (Ring > No-ring) under either drive",
          "Ring - No-ring max |θ| by 2 s at Γ = 1, paired, with the side walls and floor driven "
          "together (this engine's drive) and with the side walls only",
          "drive", ("dt-25-kept-2s@2s", "side-walls-2s@2s"), requires=("side-walls-2s@2s",)),
)
"""The study's claims (SPEC section 1), one row each."""


# ------------------------------------------------------------------------------ reading stored rows
def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a results CSV, read only (values parsed as :class:`agents.store.ResultsStore` does).

    Unlike ``ResultsStore``, it never rewrites the file: others append to these files while
    this report reads them, and a torn last line is only skipped. Empty when the file is missing.
    """
    if not path.exists():
        return []
    text = path.read_text()
    lines = list(csv.reader(io.StringIO(text)))
    if not lines:
        return []
    head, body = lines[0], lines[1:]
    if body and not text.endswith("\n"):
        body = body[:-1]
    out, seen = [], set()
    for values in body:
        if len(values) != len(head):
            continue
        row = {h: _parse(v) for h, v in zip(head, values, strict=True)}
        if row.get("eval_id") in seen:
            continue
        seen.add(row.get("eval_id"))
        out.append(row)
    return out


def _parse(value: str) -> Any:
    if value == "":
        return None
    if value in ("True", "False"):
        return value == "True"
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return value


def reading(row: dict[str, Any], series: dict[str, Any], t: float) -> dict[str, Any]:
    """One stored evaluation read at shaking time ``t``: :func:`studies.rungs.rung_values` and more.

    Adds ``bed`` (:func:`studies.rungs.bed_id`), ``signed_final_tilt`` (theta at t, deg; a
    toppled run: 90 deg with the sign of its last sample), ``first_half`` (theta(T_r + 1/(2f)) -
    theta(T_r), the first half-period after the ramp), ``ramp_half`` (the same over the ramp's
    first half-period) and ``torque_rms`` (rms torque about the centre of mass over the first
    second, µN m, where the rotation series is stored), each where the series reaches that far.
    """
    v: dict[str, Any] = dict(rung_values(row, series, t))
    v["bed"] = bed_id(row)
    ts, th = series["t"], series["theta_deg"]
    v["signed_final_tilt"] = math.copysign(TOPPLED_DEG, float(th[-1])) if v["toppled"] else v["final_tilt"]
    freq, ramp = row_drive(row)
    ramp_s, half = ramp / freq, 0.5 / freq
    if ts[-1] >= ramp_s + half - 1e-9:
        v["first_half"] = float(np.interp(ramp_s + half, ts, th) - np.interp(ramp_s, ts, th))
    if ts[-1] >= half - 1e-9:
        v["ramp_half"] = float(np.interp(half, ts, th) - np.interp(0.0, ts, th))
    rot = series.get("rotation")
    if rot is not None and "torque_Nm" in rot and len(rot["t"]) > 1 and rot["t"][-1] >= 1.0 - 1e-9:
        keep = rot["t"] <= 1.0 + 1e-9
        v["torque_rms"] = float(np.sqrt(np.mean(np.square(rot["torque_Nm"][keep])))) * 1e6
    return v


def _held_out_values(row: dict[str, Any]) -> dict[str, Any]:
    """A held-out bench row's final values (no series is stored): the keys of :func:`reading`."""
    top = bool(row.get("toppled"))
    final, sink = float(row["final_tilt_deg"]), float(row["final_sink_mm"])
    abs_final = TOPPLED_DEG if top else abs(final)
    return {"max_tilt": TOPPLED_DEG if top else abs(float(row["max_tilt_deg"])), "abs_final_tilt": abs_final,
            "final_tilt": math.nan if top else final,
            "signed_final_tilt": math.copysign(TOPPLED_DEG, final) if top else final, "sink": sink,
            "toppled": float(top), "wall": 0.0, "loss": loss(abs_final, sink), "bed": None}


Table = dict[tuple[str, float], dict[str, dict[int, dict[str, Any]]]]


def load_table(root: Path = ROOT, sources: Iterable[Source] = _SOURCE_LIST) -> Table:
    """``{(source key, Gamma): {design: {seed: values}}}`` for every source with stored rows.

    Designs are named as the ladder names them (``no-ring``, ``ring``, ``ring-ar1``,
    ``no-ring-tall``); values are :func:`reading`'s.
    """
    from shake_env.series import load_series, series_id

    results = Path(root) / "results"
    table: Table = defaultdict(lambda: defaultdict(dict))
    sources = list(sources)
    ladder = [s for s in sources if s.kind == "ladder"]
    if ladder:
        times: dict[str, set[float]] = defaultdict(set)
        for s in ladder:
            times[s.name].add(s.t)
        folder = results / "fidelity"
        for row in read_rows(folder / "results.csv"):
            run = row.get("run")
            if run not in times or row.get("status") != "ok":
                continue
            path = folder / "series" / series_file(row["eval_id"])
            if not path.exists():
                continue
            series = load_series(path)
            for t in times[run]:
                if not any(abs(t - r) < 1e-9 for r in read_times(row)):
                    continue
                try:
                    v = reading(row, series, t)
                except ValueError:  # its series ends before t
                    continue
                table[(f"{run}@{t:g}s", float(row["gamma"]))][row["design_label"]][int(row["seed"])] = v
    for s in sources:
        if s.kind == "campaign":
            folder = results / "campaign" / s.name
            for row in read_rows(folder / "results.csv"):
                design = CAMPAIGN_LABELS.get(row.get("design_label"))
                path = folder / "series" / f"{series_id(row)}.npz" if design else None
                if path is None or row.get("status") != "ok" or not path.exists():
                    continue
                if row.get("toppled") and row.get("topple_time_s") is None:
                    row = {**row, "topple_time_s": row.get("shake_time_s")}
                try:
                    v = reading(row, load_series(path), s.t)
                except ValueError:  # shaken less than s.t
                    continue
                table[(s.key, float(row["gamma"]))][design][int(row["seed"])] = v
        elif s.kind == "held-out":
            for row in read_rows(results / "bench" / "tasks" / s.name / "held-out" / "results.csv"):
                design = HELD_OUT_LABELS.get(row.get("candidate_id"))
                if design and row.get("status") == "ok":
                    g = float(row.get("scenario_gamma") or 1.0)
                    table[(s.key, g)][design][int(row["seed"])] = _held_out_values(row)
    return {k: dict(v) for k, v in table.items()}


# ------------------------------------------------------------------------------ lines and rows
@dataclass
class Line:
    """One source's reading of a claim.

    Attributes:
        source: where it comes from.
        verdict: one of :data:`VERDICTS`.
        beds: number of beds (text: a range where parts differ).
        number: the numbers with their 95 % intervals, in words.
        short: a short form of ``number`` for the summary table.
        values: per part, ``(mean, lo, hi, n)``: the numbers behind the verdict.
        note: anything the reader needs besides.
    """

    source: Source
    verdict: str
    beds: str = "–"
    number: str = ""
    short: str = ""
    values: dict[str, tuple[float, float, float, int]] = field(default_factory=dict)
    note: str = ""


@dataclass
class Row:
    """One claim: its lines, the combined verdict and a note on what it rests on."""

    claim: Claim
    lines: list[Line]
    verdict: str
    note: str

    @property
    def primary(self) -> Line:
        """The line closest to the study that has stored rows (else the first)."""
        return next((ln for ln in self.lines if ln.verdict != NOT_MEASURED), self.lines[0])


def _fmt(v: tuple[float, ...]) -> str:
    return fmt_interval(v[0], v[1], v[2], digits=3)


def _beds(ns: Iterable[int]) -> str:
    ns = sorted(set(ns))
    if not ns:
        return "–"
    return f"{ns[0]}" if len(ns) == 1 else f"{ns[0]}-{ns[-1]}"


def _not_measured(src: Source, why: str = "") -> Line:
    text = why or "no stored rows"
    return Line(src, NOT_MEASURED, number=f"not measured ({text}): `{src.fill}`", short="not measured")


def _diff(xs: dict[int, dict[str, Any]], ys: dict[int, dict[str, Any]], metric: str
          ) -> tuple[float, float, float, int]:
    """``xs - ys`` of ``metric`` on the beds both have, paired where their grains are equal, else Welch's."""
    a = {s: v[metric] for s, v in xs.items() if _finite(v.get(metric))}
    b = {s: v[metric] for s, v in ys.items() if _finite(v.get(metric))}
    if other_beds({"d": xs}, {"d": ys}) == 0:
        return paired_difference(a, b)
    m, lo, hi = welch_difference(a.values(), b.values())
    return m, lo, hi, min(len(a), len(b))


def _per_bed(values: dict[int, float]) -> tuple[float, float, float, int]:
    m, lo, hi = interval(values.values())
    return m, lo, hi, len(values)


class Reader:
    """A :data:`Table` read by the claims' measurements.

    It indexes the design contrasts of :func:`studies.ladder_stats.contrast` and the
    rectification of :func:`studies.ladder_stats.rectification_summary` by (source key, Gamma),
    each computed once.

    Args:
        table: the rows, as :func:`load_table` gives them.
    """

    def __init__(self, table: Table):
        self.table = table
        self._contrasts: dict[tuple[str, str], dict[tuple[str, float], dict[str, Any]]] = {}
        self._rect: dict[tuple[str, float], dict[str, Any]] | None = None

    def group(self, key: str, g: float) -> dict[str, dict[int, dict[str, Any]]]:
        """``{design: {seed: values}}`` of one source at one Gamma (empty when it has none)."""
        return self.table.get((key, g), {})

    def has(self, key: str) -> bool:
        """Whether the source ``key`` has any stored rows."""
        return any(k[0] == key for k in self.table)

    def contrast(self, key: str, g: float, design: str, reference: str) -> dict[str, Any] | None:
        """``design - reference`` on a source at one Gamma (:func:`studies.ladder_stats.contrast`)."""
        if (design, reference) not in self._contrasts:
            self._contrasts[(design, reference)] = {(r["rung"], r["gamma"]): r
                                                    for r in contrast(self.table, design, reference)}
        return self._contrasts[(design, reference)].get((key, g))

    def rectification(self, key: str, g: float) -> dict[str, Any] | None:
        """Ring and No-ring rectification (:func:`studies.ladder_stats.rectification_summary`), or None."""
        if self._rect is None:
            self._rect = {(r["rung"], r["gamma"]): r for r in rectification_summary(self.table)}
        return self._rect.get((key, g))


def _parts_line(src: Source, parts: list[tuple[str, tuple[float, float, float, int], str]],
                expected: int, note: str = "") -> Line:
    """A line from ``(label, (m, lo, hi, n), verdict)`` parts, ``expected`` of them for a complete line."""
    done = [p for p in parts if p[2] != NOT_MEASURED]
    if not done:
        return _not_measured(src, "fewer than 2 beds")
    verdict = combine([p[2] for p in parts], complete=len(done) >= expected)
    number = "; ".join(f"{lab}: {_fmt(v)} ({ver})" for lab, v, ver in parts)
    if len(done) < expected:
        number += f" (measured {len(done)} of the claim's {expected})"
    counts = {k: sum(p[2] == k for p in done) for k in (REPRODUCED, PARTLY, NOT_REPRODUCED)}
    short = (number if len(parts) == 1 else
             f"{counts[REPRODUCED]} of {expected} reproduced, {counts[PARTLY]} partly, "
             f"{counts[NOT_REPRODUCED]} not")
    return Line(src, verdict, _beds(v[3] for _, v, ver in done), number, short,
                {lab: v for lab, v, _ in parts}, note)


def _tilt_readings(group: dict[str, dict[int, dict[str, Any]]], design: str) -> dict[str, Any] | None:
    by_seed = group.get(design)
    if not by_seed or len(by_seed) < 2:
        return None
    vals = list(by_seed.values())
    signed = [v["signed_final_tilt"] for v in vals]
    n = len(vals)
    return {"abs": (*interval([v["max_tilt"] for v in vals]), n),
            "abs_final": (*interval([v["abs_final_tilt"] for v in vals]), n),
            "signed": (*interval(signed), n),
            "ccw": sum(s > 0 for s in signed), "n": n, "toppled": int(sum(v["toppled"] for v in vals))}


def _measure_tilt_value(claim: Claim, src: Source, rd: Reader) -> Line:
    p = claim.params
    r = _tilt_readings(rd.group(src.key, 1.0), p["design"])
    if r is None:
        return _not_measured(src, "fewer than 2 beds")
    verdict = value_verdict(p["figure"], *r["abs"][:3])
    t = f"{src.t:g} s"
    number = (f"max |θ| {_fmt(r['abs'])} deg; signed θ({t}) {_fmt(r['signed'])} deg; final lean "
              f"counterclockwise on {r['ccw']} of {r['n']} beds")
    note = f"{r['toppled']} toppled, scored 90 deg" if r["toppled"] else ""
    return Line(src, verdict, str(r["n"]), number, f"max |θ| {_fmt(r['abs'])} deg",
                {"max_tilt": r["abs"], "signed_final_tilt": r["signed"]}, note)


def _gamma_label(g: float) -> str:
    return f"Γ {g:g}"


def _measure_contrast(claim: Claim, src: Source, rd: Reader, metric: str, design: str, reference: str,
                      rule: Callable[[float, float, float, float], str]) -> Line:
    parts = []
    for g in claim.gammas:
        rec = rd.contrast(src.key, g, design, reference)
        if rec is None:
            continue
        n = rec["beds"]
        v = (*rec[metric], n)
        parts.append((_gamma_label(g), v, rule(g, *rec[metric])))
    welch = [g for g in claim.gammas
             if (rec := rd.contrast(src.key, g, design, reference)) is not None and not rec["paired"]]
    note = f"Welch's at {', '.join(_gamma_label(g) for g in welch)} (other grains)" if welch else ""
    return _parts_line(src, parts, len(claim.gammas), note)


def _measure_sink_alike(claim: Claim, src: Source, rd: Reader) -> Line:
    return _measure_contrast(claim, src, rd, "sink", "ring", "no-ring",
                             lambda g, m, lo, hi: alike_verdict(m, lo, hi))


def _measure_ring_more(claim: Claim, src: Source, rd: Reader) -> Line:
    return _measure_contrast(claim, src, rd, "max_tilt", "ring", "no-ring",
                             lambda g, m, lo, hi: order_verdict(+1, m, lo, hi))


def _gaps(rd: Reader, key: str, g: float, a: str, b: str, metric: str) -> dict[int, float]:
    """Per bed ``a - b`` of ``metric`` at one Gamma, on the beds both ran from equal grains."""
    grp = rd.group(key, g)
    xs, ys = grp.get(a, {}), grp.get(b, {})
    return {s: xs[s][metric] - ys[s][metric] for s in set(xs) & set(ys)
            if xs[s].get("bed") == ys[s].get("bed") and _finite(xs[s][metric], ys[s][metric])}


def _measure_closer(claim: Claim, src: Source, rd: Reader) -> Line:
    g1, g15 = claim.gammas
    at1 = _gaps(rd, src.key, g1, "ring", "no-ring", "max_tilt")
    at15 = _gaps(rd, src.key, g15, "ring", "no-ring", "max_tilt")
    v = paired_difference(at15, at1)
    ver = order_verdict(-1, *v[:3])
    if ver == NOT_MEASURED:
        return _not_measured(src, "no Gamma 1 and 1.5 on 2 shared beds")
    gap1, gap15 = interval(at1.values()), interval(at15.values())
    number = (f"gap(Γ 1.5) - gap(Γ 1) {_fmt(v)} deg; gap at Γ 1 {_fmt(gap1)}, at Γ 1.5 {_fmt(gap15)}")
    return Line(src, ver, str(v[3]), number, f"{_fmt(v)} deg", {"gap_difference": v})


def _measure_ccw(claim: Claim, src: Source, rd: Reader) -> Line:
    grp = rd.group(src.key, 1.0)
    parts, ccw, ramp_text = [], [], []
    for d in ("no-ring", "ring"):
        vals = [v["first_half"] for v in grp.get(d, {}).values() if _finite(v.get("first_half"))]
        ramp = [v["ramp_half"] for v in grp.get(d, {}).values() if _finite(v.get("ramp_half"))]
        if len(vals) < 2:
            continue
        v = (*interval(vals), len(vals))
        parts.append((DESIGN_NAMES[d], v, order_verdict(+1, *v[:3])))
        ccw.append(f"{DESIGN_NAMES[d]} {sum(x > 0 for x in vals)} of {len(vals)}")
        ramp_text.append(f"{DESIGN_NAMES[d]} {_fmt(interval(ramp))} deg, counterclockwise on "
                         f"{sum(x > 0 for x in ramp)} of {len(ramp)}")
    line = _parts_line(src, parts, 2)
    if parts:
        line.number += " deg; counterclockwise on " + ", ".join(ccw) + " beds"
        line.note = "not counted, the ramp's first half-period (amplitude up to A/2): " + "; ".join(ramp_text)
    return line


def _measure_rectification(claim: Claim, src: Source, rd: Reader) -> Line:
    rec = rd.rectification(src.key, 1.0)
    if rec is None:
        return _not_measured(src, "no rotation series")
    m, lo, hi = rec["diff_rect_fraction"]
    n = rec["beds"]
    ver = order_verdict(-1, m, lo, hi)
    if ver == NOT_MEASURED:
        return _not_measured(src, "fewer than 2 beds with the measure")
    number = (f"Ring - No-ring {fmt_interval(m, lo, hi, digits=2)}; No-ring "
              f"{fmt_interval(*rec['no-ring_rect_fraction'], digits=2)}, Ring "
              f"{fmt_interval(*rec['ring_rect_fraction'], digits=2)}")
    return Line(src, ver, str(n), number, f"{fmt_interval(m, lo, hi, digits=2)}",
                {"rect_fraction_difference": (m, lo, hi, n)},
                "" if rec["paired"] else "Welch's (other grains)")


def _measure_torque(claim: Claim, src: Source, rd: Reader) -> Line:
    grp = rd.group(src.key, 1.0)
    xs = {s: v for s, v in grp.get("ring", {}).items() if _finite(v.get("torque_rms"))}
    ys = {s: v for s, v in grp.get("no-ring", {}).items() if _finite(v.get("torque_rms"))}
    v = _diff(xs, ys, "torque_rms")
    ver = alike_verdict(*v[:3])
    if ver == NOT_MEASURED:
        return _not_measured(src, "fewer than 2 beds with the rotation series")
    a, b = interval(v2["torque_rms"] for v2 in xs.values()), interval(v2["torque_rms"] for v2 in ys.values())
    number = f"Ring - No-ring {_fmt(v)} µN m; No-ring {_fmt(b)}, Ring {_fmt(a)}"
    return Line(src, ver, str(v[3]), number, f"{_fmt(v)} µN m", {"torque_rms_difference": v})


_AR_PAIRS = (("ring-ar1", "no-ring", "AR 1"), ("ring", "no-ring-tall", "AR 1.1125"))


def _measure_legs(claim: Claim, src: Source, rd: Reader) -> Line:
    parts = []
    smallest = min(claim.gammas)
    for legs, flat, lab in _AR_PAIRS:
        for g in claim.gammas:
            rec = rd.contrast(src.key, g, legs, flat)
            if rec is None:
                continue
            m, lo, hi = rec["abs_final_tilt"]
            rule = at_most_verdict(m, lo, hi) if g == smallest else order_verdict(+1, m, lo, hi)
            parts.append((f"{lab} {_gamma_label(g)}", (m, lo, hi, rec["beds"]), rule))
    return _parts_line(src, parts, len(_AR_PAIRS) * len(claim.gammas))


def _gammas_of(rd: Reader, key: str) -> list[float]:
    return sorted(g for k, g in rd.table if k == key)


def _mean_over_gammas(per_gamma: list[dict[int, float]]) -> dict[int, float]:
    """Per bed, the mean over Gammas of a per-bed quantity, for beds that have it at every Gamma."""
    seeds = set.intersection(*(set(d) for d in per_gamma)) if per_gamma else set()
    return {s: float(np.mean([d[s] for d in per_gamma])) for s in seeds}


def _measure_ring_less(claim: Claim, src: Source, rd: Reader) -> Line:
    per_gamma = []
    gammas = _gammas_of(rd, src.key)
    for g in gammas:
        tall = _gaps(rd, src.key, g, "ring", "no-ring-tall", "abs_final_tilt")
        square = _gaps(rd, src.key, g, "ring-ar1", "no-ring", "abs_final_tilt")
        both = set(tall) & set(square)
        if both:
            per_gamma.append({s: tall[s] - square[s] for s in both})
    v = _per_bed(_mean_over_gammas(per_gamma))
    ver = order_verdict(-1, *v[:3])
    if ver == NOT_MEASURED:
        return _not_measured(src, "the four bodies on fewer than 2 shared beds")
    number = f"{_fmt(v)} deg over {', '.join(_gamma_label(g) for g in gammas)}"
    return Line(src, ver, str(v[3]), number, f"{_fmt(v)} deg", {"ring_effect_difference": v})


def _measure_taller(claim: Claim, src: Source, rd: Reader) -> Line:
    parts = []
    gammas = _gammas_of(rd, src.key)
    for tall, short, lab in (("no-ring-tall", "no-ring", "No-ring tall - No-ring"),
                             ("ring", "ring-ar1", "Ring - Ring AR1")):
        per = [d for g in gammas if (d := _gaps(rd, src.key, g, tall, short, "max_tilt"))]
        v = _per_bed(_mean_over_gammas(per))
        parts.append((lab, v, order_verdict(+1, *v[:3])))
    line = _parts_line(src, parts, 2)
    if line.verdict != NOT_MEASURED:
        line.note = f"over {', '.join(_gamma_label(g) for g in gammas)}"
    return line


READINGS = (("abs", "max |θ|"), ("abs_final", "|θ| at the end"), ("signed", "θ at the end, signed"))
"""The readings of Fig. 7's tilts: absolute maximum, absolute at the end, signed at the end."""


def _measure_readings(claim: Claim, src: Source, rd: Reader) -> Line:
    grp = rd.group(src.key, 1.0)
    nr, ring = _tilt_readings(grp, "no-ring"), _tilt_readings(grp, "ring")
    if nr is None or ring is None:
        return _not_measured(src, "fewer than 2 beds")
    out, parts = {}, []
    for key, label in READINGS:
        ver = combine([value_verdict(10.0, *nr[key][:3]), value_verdict(50.0, *ring[key][:3])])
        out[key] = ver
        parts.append(f"{label}: No-ring {_fmt(nr[key])}, Ring {_fmt(ring[key])} deg ({ver})")
    best = min(out.values(), key=VERDICTS.index)
    number = "; ".join(parts) + (f"; final lean counterclockwise: No-ring {nr['ccw']} of {nr['n']}, "
                                 f"Ring {ring['ccw']} of {ring['n']}")
    values = {f"{d} {k}": r[k] for d, r in (("no-ring", nr), ("ring", ring)) for k, _ in READINGS}
    short = "; ".join(f"{label}: {out[key]}" for key, label in READINGS)
    return Line(src, best, _beds((nr["n"], ring["n"])), number, short, values)


def _measure_drive(claim: Claim, src: Source, rd: Reader) -> Line:
    rec = rd.contrast(src.key, 1.0, "ring", "no-ring")
    if rec is None:
        return _not_measured(src)
    m, lo, hi = rec["max_tilt"]
    ver = order_verdict(+1, m, lo, hi)
    number = f"Ring - No-ring {fmt_interval(m, lo, hi)} deg"
    line = Line(src, ver, str(rec["beds"]), number, number, {"max_tilt_difference": (m, lo, hi, rec["beds"])})
    base = claim.sources[0]
    if src.key != base and rd.has(base):
        a, b = rd.group(base, 1.0), rd.group(src.key, 1.0)
        diff = paired_differences(rd.table, base, src.key, 1.0, paired=other_beds(a, b) == 0,
                                  metrics=("max_tilt",))
        if diff is not None and "max_tilt" in diff["pooled"]:
            line.note = (f"this drive - `{base}` max |θ|, pooled over the designs: "
                         f"{_fmt(diff['pooled']['max_tilt'])} deg; {diff['n_significant']} of "
                         f"{diff['n_tests']} designs differ")
    return line


MEASURES: dict[str, Callable[[Claim, Source, Reader], Line]] = {
    "tilt-value": _measure_tilt_value,
    "sink-alike": _measure_sink_alike,
    "ring-more": _measure_ring_more,
    "closer": _measure_closer,
    "counterclockwise": _measure_ccw,
    "rectification": _measure_rectification,
    "torque-alike": _measure_torque,
    "legs-more": _measure_legs,
    "ring-less": _measure_ring_less,
    "taller": _measure_taller,
    "readings": _measure_readings,
    "drive": _measure_drive,
}
"""Per :attr:`Claim.kind`, the function that makes one source's line."""


def claim_row(claim: Claim, rd: Reader) -> Row:
    """One claim's lines (one per source), combined verdict and note."""
    lines = []
    for key in claim.sources:
        src = SOURCES[key]
        lines.append(MEASURES[claim.kind](claim, src, rd) if rd.has(key) else _not_measured(src))
    measured = [ln for ln in lines if ln.verdict != NOT_MEASURED]
    missing = [key for key in claim.requires if not rd.has(key)]
    if missing:
        runs = ", ".join(f"`{SOURCES[k].name}`" for k in missing)
        return Row(claim, lines, NOT_MEASURED, f"needs {runs}: `{SOURCES[missing[0]].fill}`")
    verdict = combine(ln.verdict for ln in measured)
    if not measured:
        note = f"nothing stored: `{SOURCES[claim.sources[0]].fill}`"
    elif len(measured) == 1:
        note = f"rests on one run: `{measured[0].source.key}`"
    else:
        counts = [sum(ln.verdict == v for ln in measured) for v in (REPRODUCED, PARTLY, NOT_REPRODUCED)]
        note = (f"{len(measured)} runs: {counts[0]} reproduce it, {counts[1]} partly, "
                f"{counts[2]} not")
    return Row(claim, lines, verdict, note)


def reproduction_rows(root: Path = ROOT, table: Table | None = None) -> list[Row]:
    """The report's rows, one per claim of :data:`CLAIMS`, from the stored results under ``root``."""
    rd = Reader(load_table(root) if table is None else table)
    return [claim_row(c, rd) for c in CLAIMS]


# ------------------------------------------------------------------------------ the page
def _cell(v: Any) -> str:
    """A table cell: pipes escaped (``|θ|`` would end the cell)."""
    return re.sub(r"(?<!\\)\|", r"\\|", str(v))


def _md(heads: list[str], rows: list[list[Any]]) -> str:
    from agents.report import markdown_table

    keys = [f"c{i}" for i in range(len(heads))]
    return markdown_table([dict(zip(keys, map(_cell, r), strict=True)) for r in rows], keys, heads)


def _link(src: Source) -> str:
    return f"[{src.link.removeprefix('../')}]({src.link})"


def _order_words(v: tuple[float, ...]) -> str:
    words = {REPRODUCED: "resolved, the study's direction", PARTLY: "the study's direction, not resolved",
             NOT_REPRODUCED: "against the study's direction", NOT_MEASURED: "no interval"}
    return words[order_verdict(+1, *v[:3])]


def reliance(rows: list[Row]) -> str:
    """The page's opening paragraph, from the rows: what design work can rest on, and what not."""
    by = {r.claim.key: r for r in rows}
    parts = ["**What to rely on.** For design work, rely on the *order* of designs on one preset, judged by "
             "paired differences on beds the search did not use (held-out beds); whether a preset keeps the "
             "order of richer ones is the fidelity ladder's question (docs/fidelity.md)."]
    held = next((ln for ln in by["fig9-ring-more"].lines if ln.source.kind == "held-out"), None)
    if held is not None and held.verdict != NOT_MEASURED:
        v = held.values[_gamma_label(1.0)]
        parts.append(f"On the default preset `fast-dt25` at Γ = 1 over 1 s, Ring - No-ring max |θ| on the "
                     f"held-out beds 100-105 is {_fmt(v)} deg ({v[3]} beds; {_order_words(v)}).")
    tilt, n_runs = [], 0
    for key, fig in (("fig7-no-ring-tilt", 10), ("fig7-ring-tilt", 50)):
        r = by[key]
        means = [ln.values["max_tilt"][0] for ln in r.lines if ln.verdict != NOT_MEASURED]
        n_runs = max(n_runs, len(means))
        if means:
            tilt.append(f"{DESIGN_NAMES[r.claim.params['design']]} {min(means):.0f}-{max(means):.0f} deg "
                        f"(the study: about {fig}; verdict: {r.verdict})")
    if tilt:
        parts.append("Do not rely on absolute tilts over the study's 8 s: at Γ = 1 the mean over beds of max "
                     f"|θ| by 8 s is, on the {n_runs} runs stored, " + "; ".join(tilt) + ". Every number "
                     "below comes with its interval and bed count; few beds give wide intervals, which a "
                     "verdict of *partly* often reflects.")
    else:
        parts.append("Absolute tilts over the study's 8 s are not measured here.")
    return " ".join(parts)


RULES = (
    "- **Value** (the study's figure, e.g. \"around 10 deg\"): *reproduced* when the figure lies in the "
    "engine's 95 % interval, *not reproduced* when it lies outside.",
    "- **Order** (one design more than another): *reproduced* when the difference's 95 % interval excludes 0 "
    "on the study's side, *partly* when its mean is on the study's side but the interval includes 0, *not "
    "reproduced* when its mean is on the other side (resolved or not).",
    "- **Alike** (\"no difference\"): the figure is a difference of 0: *reproduced* when 0 lies in the "
    "interval, *not reproduced* when the difference is resolved. **At most** (\"not more tilted\"): "
    "*reproduced* unless the difference is resolved above 0.",
    "- **Not measured**: no stored rows, or fewer than 2 beds (no interval). A not-measured line names the "
    "run that would measure it.",
    "- A line made of parts (per Γ, design or pair) combines them: *reproduced* when every part is, *not "
    "reproduced* when none is, *partly* otherwise; a line lacking some of the claim's parts (a Γ it did not "
    "run) is at most *partly*.",
    "- A claim's verdict combines its measured lines the same way (*partly*: it holds on some runs only); "
    "the note says when it rests on one run. Lines are listed closest to the study first (its box and bed, "
    "then its shaking time, then its stiffness).",
    "- Intervals: mean and 95 % Student t over beds; differences between designs paired on shared beds "
    "(Welch's where the two designs' rows of a seed started from other grains). A toppled run (past 80 deg "
    "or at a side wall) counts as 90 deg. θ > 0 is counterclockwise (x to the right, z up: `dem.observe`); "
    "the walls first move right.",
)
"""The verdict rules as the page states them (the module docstring states the same)."""


def page(rows: list[Row]) -> str:
    """The Markdown of ``docs/reproduction.md``."""
    text = [
        "# Reproduction of the study, claim by claim",
        "",
        f"Generated by `{COMMAND}` (`studies/reproduction.py`) from the stored results only: the fidelity "
        "ladder ([fidelity.md](fidelity.md), `results/fidelity/`), the study's campaigns "
        "([campaign.md](campaign.md), `results/campaign/`) and the held-out beds of the task bench "
        "([tasks.md](tasks.md), `results/bench/tasks/`); regenerate it when results are added. The study: "
        "\"Sink vs. tilt penetration into shaken dry granular matter: the role of foundation\", Phys. Rev. E "
        "105, 024903 (2022), its claims as the project's spec states them.",
        "",
        reliance(rows),
        "",
        "## Verdict rules",
        "",
        *RULES,
        "",
        "## Verdicts",
        "",
        "One row per claim. *Closest run*: the stored run nearest to the study's setup; the claim's section "
        "below lists every run's reading.",
        "",
    ]
    table = []
    for i, r in enumerate(rows, 1):
        p = r.primary
        table.append([i, f"[{r.claim.figure_ref}](#{_anchor(i, r.claim)}): {r.claim.text}", r.claim.figure,
                      f"`{p.source.key}`" if p.verdict != NOT_MEASURED else "–",
                      p.short or p.number, f"**{r.verdict}** ({r.note})"])
    text += [_md(["#", "claim", "study's figure", "closest run", "engine gives (95 % interval)", "verdict"],
                 table), ""]
    text += ["## Claim by claim", ""]
    heads = ["run", "preset and box", "bed preparation", "shaken", "beds", "engine gives (95 % interval)",
             "verdict", "source"]
    for i, r in enumerate(rows, 1):
        text += [f"### {i}. {r.claim.figure_ref}: {r.claim.key}", "",
                 f"{r.claim.text} The study: {r.claim.figure}. The engine's number: {r.claim.measure}.", "",
                 f"Verdict: **{r.verdict}** ({r.note}).", ""]
        body = []
        for ln in r.lines:
            s = ln.source
            number = ln.number + (f" *({ln.note})*" if ln.note else "")
            body.append([f"`{s.key}`", s.preset, s.bed, f"{s.t:g} s", ln.beds, number, ln.verdict,
                         _link(s) if ln.verdict != NOT_MEASURED else "–"])
        text += [_md(heads, body), ""]
    fills: dict[str, list[str]] = defaultdict(list)
    for r in rows:
        for ln in r.lines:
            if ln.verdict == NOT_MEASURED:
                fills[ln.source.fill].append(r.claim.key)
    text += ["## Not measured", ""]
    if fills:
        text += ["The lines above that read *not measured*, and the runs that would fill them:", ""]
        text += [f"- `{fill}`: {', '.join(dict.fromkeys(keys))}" for fill, keys in fills.items()]
    else:
        text.append("Every line has stored rows.")
    return "\n".join(text) + "\n"


def _anchor(i: int, claim: Claim) -> str:
    """The GitHub anchor of a claim's section heading."""
    head = f"{i}. {claim.figure_ref}: {claim.key}".lower()
    return "".join(c for c in head.replace(" ", "-") if c.isalnum() or c in "-_")


def write(out: str | Path = ROOT / "docs" / "reproduction.md", root: Path = ROOT) -> Path:
    """Write the report to ``out`` from the stored results under ``root``; returns ``out``."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page(reproduction_rows(root)))
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m studies.reproduction``."""
    p = argparse.ArgumentParser(prog="python -m studies.reproduction", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("docs/reproduction.md"),
                   help="the page to write (default docs/reproduction.md)")
    p.add_argument("--root", type=Path, default=ROOT, help="the repository whose results/ are read")
    a = p.parse_args(argv)
    print(write(a.out, a.root))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
