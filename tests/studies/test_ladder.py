"""The fidelity ladder: nested time rungs, resume, statistics on known answers, report, CLI errors."""

import json

import numpy as np
import pytest
from scipy import stats

import dem
from agents.stats import interval
from agents.store import ResultsStore
from shake_cli import main as cli_main
from shake_env import Design, Scenario, evaluate
from shake_env.bed_cache import bed_digest, bed_history
from shake_env.spaces import ActionSpace, default_aspect_ratio_range
from studies import ladder, rungs
from studies import ladder_report as lr
from studies import ladder_stats as ls
from studies.ladder import runner

TINY = dem.get_preset("tiny")


def test_time_rungs_are_read_from_one_longer_run_and_resume(bed_cache, tmp_path):
    table = {
        "long": ladder.Run("long", "time", TINY, 0.2, read_at=(0.1, 0.2)),
        "short": ladder.Run("short", "time", TINY, 0.1),
    }
    designs = {"no-ring": Design.no_ring(), "ring": Design.ring()}
    out = tmp_path / "lad"
    kw = dict(
        gammas=(1.0,),
        seeds=[0],
        out=out,
        workers=0,
        cache_dir=bed_cache,
        progress=False,
        designs=designs,
        run_table=table,
    )
    c = ladder.run_ladder(["long", "short"], **kw)
    assert c == {"planned": 4, "skipped": 0, "ok": 4, "failed": 0}
    assert ladder.run_ladder(["long", "short"], **kw)["skipped"] == 4  # resumed: nothing re-run
    rows, series = rungs.load(out)
    t = rungs.rung_table(rows, series)
    for d in designs:
        at = t[("long@0.1s", 1.0)][d][0]
        short = evaluate(
            designs[d],
            Scenario(name="s", gamma=1.0, duration=0.1),
            seed=0,
            preset=TINY,
            cache_dir=bed_cache,
            topple_deg=ladder.STOP_TILT_DEG,
        ).metrics
        # the first 0.1 s of a 0.2 s run are bitwise the 0.1 s run
        assert at["sink"] == short["final_sink_mm"] and at["final_tilt"] == short["final_tilt_deg"]
        assert at["max_tilt"] == short["max_tilt_deg"]
        assert t[("short@0.1s", 1.0)][d][0] == at
    # every row names the grains it started from
    digest = bed_digest(TINY, 0, bed_cache)
    assert digest.startswith("sha256:") and {r["bed_digest"] for r in rows} == {digest}
    # and the drive its rectification is read against
    assert {(r["frequency"], r["ramp_periods"]) for r in rows} == {(5.0, TINY.shake.ramp_periods)}
    man = json.loads((out / "ladder.json").read_text())
    assert set(man["runs"]) == {"long", "short"} and man["seeds"] == [0]
    assert man["planned"] == sorted(r["eval_id"] for r in rows)
    paths = lr.write_report(out)
    text = (out / "report.md").read_text()
    assert "## What ran" in text and "long@0.2s" in text and all(p.exists() for p in paths)
    assert any(p.suffix == ".png" for p in paths)
    # two runs compared over time: one figure of both, per Gamma
    (pair,) = lr.plot_pairs(rows, series, out / "figs", pairs=[("long", "short")])
    assert pair.name == "pair_long_vs_short_G1.png" and pair.stat().st_size > 0
    assert lr.plot_pairs(rows, series, out / "figs", pairs=[("long", "missing")]) == []
    # rows stored before digests were recorded get one back where this machine's bed is theirs;
    # a row whose bed had another density (made on other grains) is marked unverified
    store = ResultsStore(out / "results.csv")
    ids = sorted(store.ids())
    with pytest.raises(KeyError, match="nope"):  # checked before any row changes
        store.update({ids[0]: {"bed_digest": None}, "nope": {"bed_digest": None}})
    assert store.get(ids[0])["bed_digest"] == digest
    store.update({eid: {"bed_digest": None} for eid in ids})
    moved = store.get(ids[0])["bed_effective_density"] * (1 + 1e-12)
    store.update({ids[0]: {"bed_effective_density": moved}})
    c = ladder.backfill_bed_digests(out, bed_cache, run_table=table, progress=False)
    assert c == {"verified": 3, "unverified": 1, "skipped": 0}
    back = {r["eval_id"]: r["bed_digest"] for r in ResultsStore(out / "results.csv").rows}
    assert back[ids[0]].startswith(ladder.UNVERIFIED) and all(back[e] == digest for e in ids[1:])
    assert ladder.backfill_bed_digests(out, bed_cache, run_table=table, progress=False)["skipped"] == 4


def test_manifest_keeps_what_each_invocation_asked(tmp_path):
    table = ladder.runs()
    path = tmp_path / "ladder.json"
    # a manifest from before 'planned' was recorded asked every run for all of it
    path.write_text(json.dumps({"runs": {"dt-25": {}}, "gammas": [1.0], "seeds": [0, 1],
                                "designs": {"a": "", "b": ""}}))
    designs = ladder.design_set()
    runner._write_manifest(path, [table["fast-4s"]], [1.0], [5], {"ring": designs["ring"]}, 80.0)
    man = json.loads(path.read_text())
    old = [f"dt-25/G1/{d}/s{s}" for d in "ab" for s in (0, 1)]
    assert man["planned"] == sorted([*old, "fast-4s/G1/ring/s5"])
    md = lr.coverage_markdown([], man)
    assert "| dt-25 | 1 | 0 | 0 | 4 |" in md and "| fast-4s | 1 | 0 | 0 | 1 |" in md
    # an evaluation resumed from a checkpoint: its wall is the sum over processes (wall_time_s),
    # not the last process's (eval_wall_s)
    resumed = {"run": "dt-25", "gamma": 1.0, "status": "ok", "wall_time_s": 3000.0, "eval_wall_s": 400.0}
    old_row = {"run": "fast-4s", "gamma": 1.0, "status": "ok", "eval_wall_s": 120.0}
    md = lr.coverage_markdown([resumed, old_row], man)
    assert "| dt-25 | 1 | 1 | 0 | 4 | 3000 (median) |" in md
    assert "| fast-4s | 1 | 1 | 0 | 1 | 120 (median) |" in md


def test_long_pairs_are_the_runs_compared_past_one_second():
    comps = [("a@2s", "b@2s"), ("a@4s", "b@4s"), ("c@1s", "d@1s"), ("e@2s", "e@1s"), ("f@4s", "g@2s")]
    assert lr.long_pairs(comps) == [("a", "b")]
    assert {("strict-8s", "fast-kept-8s"), ("paper-2s", "spec-kept-2s")} <= set(lr.long_pairs())


def test_run_rejects_bad_read_times():
    with pytest.raises(ValueError, match="read_at"):
        ladder.Run("x", "time", TINY, 1.0, read_at=(2.0,))
    with pytest.raises(ValueError, match="duration"):
        ladder.Run("x", "time", TINY, 0.0)


def test_ladder_runs_and_designs_are_as_documented():
    runs = ladder.runs()
    assert {"fast-4s", "fast-areal", "box-20", "kn-1.2e5", "fast-8s", "spec-bed", "strict", "corner"} <= set(
        runs
    )
    fast = dem.get_preset("fast")
    assert runs["fast-4s"].preset == fast and runs["fast-4s"].read_at == (1.0, 2.0, 4.0)
    assert runs["fast-areal"].density_ratio == 2.5 and runs["fast-areal"].preset == fast
    # one thing at a time: the stiffer rungs keep fast's bed and shaking, and re-settle its beds
    for name, kn in (("kn-1.2e5", 1.2e5), ("strict", 4e6)):
        p = runs[name].preset
        assert (
            p.contact.kn == kn and p.bed == fast.bed and p.shake == fast.shake and p.bed_from == fast
        )
    # the time-step rungs change only dt: t_c/25 and t_c/20 instead of t_c/50
    for name, factor in (("dt-25", 2.0), ("dt-20", 2.5)):
        p = runs[name].preset
        assert p.solver.dt == pytest.approx(factor * fast.solver.dt, rel=1e-12)
        assert p.contact == fast.contact and p.bed == fast.bed and p.shake == fast.shake
        assert p.bed_from == fast and runs[name].duration == 1.0
    # the rungs stored before the preparation axis ran on beds whose history was wiped; the
    # preparation axis holds the contacts and step and changes only how the beds were prepared
    for name in ("kn-1.2e5", "strict", "dt-25", "dt-20", "fast-wiped"):
        assert runs[name].preset.bed_history == "wiped"
    for name in ("dt-25-kept", "kn-1.2e5-kept", "fast-kept"):
        assert bed_history(runs[name].preset) == "kept"
    assert runs["fast-wiped"].preset.contact == fast.contact
    wiped = runs["fast-wiped"].preset
    assert wiped.solver == fast.solver and wiped.bed_from == fast
    dep = runs["dt-25-dep"].preset
    assert "bed_from" not in dep.extra and dep.solver == runs["dt-25"].preset.solver
    assert "bed_from" not in fast.extra  # building the ladder leaves the fast preset alone
    # the floor axis changes only the floor: the same preset, beds and step, grains glued
    flat, glued = runs["dt-25-kept-2s"].preset, runs["glued-2s"].preset
    assert flat == runs["dt-25-kept"].preset and not flat.glued_floor
    assert glued == flat.replace(name=glued.name, glued_floor=True) and glued.extra == flat.extra
    assert runs["spec-bed"].preset.bed == dem.get_preset("paper").bed
    assert runs["spec-bed-areal"].preset == runs["spec-bed"].preset
    assert runs["spec-bed-areal"].density_ratio == 2.5
    from shake_cli.fidelity import DEFAULT_RUNS

    assert set(DEFAULT_RUNS.split(",")) == set(runs)  # the default queue is the whole ladder
    assert runs["spec-bed"].preset.contact == fast.contact
    assert runs["corner"].duration == 8.0 and runs["corner"].preset.bed.box_width == 0.30
    d = ladder.design_set()
    assert len(d) == 8 and set(Design.REFERENCE_NAMES) <= set(d)
    params = np.array([ActionSpace().to_action(x) for k, x in d.items() if k.startswith("lhs")])
    # Latin hypercube: the four parametric designs fall in four different quarters of every axis
    for col in params[:, :4].T:
        assert len(set(np.floor((col + 1) * 2).clip(0, 3))) == 4


def _table(losses: dict[str, list[float]], rung: str):
    return {(rung, 1.0): {d: {s: {"loss": v} for s, v in enumerate(vals)} for d, vals in losses.items()}}


def test_compare_known_orders():
    rng = np.random.default_rng(0)
    means = {"a": 1.0, "b": 2.0, "c": 3.0, "d": 4.0}
    rich = {d: list(m + 0.1 * rng.standard_normal(6)) for d, m in means.items()}
    same = {d: list(m + 0.1 * rng.standard_normal(6)) for d, m in means.items()}
    rev = {d: list(5.0 - m + 0.1 * rng.standard_normal(6)) for d, m in means.items()}
    table = {**_table(rich, "rich"), **_table(same, "same"), **_table(rev, "rev")}
    c = ls.compare(table, "rich", "same", 1.0)
    assert c["tau"] == pytest.approx(1.0) and c["n_significant"] == 6 and c["n_hold"] == 6
    assert c["tau_lo"] <= 1.0 <= c["tau_hi"] + 1e-12
    r = ls.compare(table, "rich", "rev", 1.0)
    assert r["tau"] == pytest.approx(-1.0) and r["n_hold"] == 0 and r["n_significant"] == 6
    # too few shared beds or designs: no comparison
    assert ls.compare(_table({k: v[:2] for k, v in rich.items()}, "x") | table, "x", "rich", 1.0) is None
    assert ls.compare(table, "rich", "missing", 1.0) is None


def _full_table(values, rung):
    """``{(rung, 1): {design: {seed: {metric: v}}}}`` with the same value for every metric."""
    return {(rung, 1.0): {d: {s: dict.fromkeys(rungs.METRICS, v) for s, v in enumerate(vals)}
                          for d, vals in values.items()}}


def test_paired_differences_see_a_shift_and_not_noise():
    rng = np.random.default_rng(1)
    spread = np.array([-1.5, 0.3, -0.9, 1.5, -0.3, 0.9])  # bed-to-bed, sd 1.12
    rich = {d: list(m + spread) for d, m in {"a": 1.0, "b": 5.0, "c": 9.0}.items()}
    shifted = {d: [v + 1.0 + 0.01 * rng.standard_normal() for v in vals] for d, vals in rich.items()}
    table = {**_full_table(rich, "rich"), **_full_table(rich, "same"), **_full_table(shifted, "up")}
    up = ls.paired_differences(table, "rich", "up", 1.0)
    assert up["n_tests"] == 12 and up["n_significant"] == 12  # 3 designs x 4 metrics, all +1
    m, lo, hi, n = up["pooled"]["loss"]
    assert n == 18 and m == pytest.approx(1.0, abs=0.01) and lo > 0.9 and hi < 1.1
    # a shift of 1 against a bed-to-bed spread of 1.1: the paired test sees it, the two means'
    # intervals (half-width 1.18 on 6 beds) still overlap
    assert up["n_overlap"] == 12
    same = ls.paired_differences(table, "rich", "same", 1.0)
    assert same["n_significant"] == 0 and same["pooled"]["sink"][0] == 0.0
    few = _full_table({d: v[:2] for d, v in rich.items()}, "few")
    assert ls.paired_differences({**table, **few}, "rich", "few", 1.0) is None
    assert ls.paired_differences(table, "rich", "missing", 1.0) is None


def test_rectification_between_rungs_is_paired_on_the_beds_with_the_measure():
    spread = [-0.6, 0.2, -0.4, 0.6, -0.2, 0.4]
    rich = {("r", 1.0): {"no-ring": {}, "ring": {}}}
    cheap = {("c", 1.0): {"no-ring": {}, "ring": {}}}
    for s, e in enumerate(spread):
        base = {m: 1.0 for m in rungs.METRICS}
        rich[("r", 1.0)]["no-ring"][s] = {**base, "ratchet": 1.5 + e, "rect_fraction": 0.7 + e / 10}
        rich[("r", 1.0)]["ring"][s] = {**base, "ratchet": 3.0 + e, "rect_fraction": 0.5 + e / 10}
        # the cheaper rung: the No-ring ratchets 1 deg/period less on every bed, the Ring alike;
        # bed 5's No-ring toppled before a whole period (no measure)
        nr = {**base, "ratchet": 0.5 + e, "rect_fraction": 0.7 + e / 10} if s != 5 else dict(base)
        cheap[("c", 1.0)]["no-ring"][s] = nr
        cheap[("c", 1.0)]["ring"][s] = {**base, "ratchet": 3.0 + e, "rect_fraction": 0.5 + e / 10}
    table = {**rich, **cheap}
    d = ls.paired_differences(table, "r", "c", 1.0, paired=True, metrics=rungs.RECTIFICATION)
    by = {(r["design"], r["metric"]): r for r in d["per_design"]}
    assert by[("no-ring", "ratchet")]["beds"] == 5 and by[("ring", "ratchet")]["beds"] == 6
    nr, ring = by[("no-ring", "ratchet")], by[("ring", "ratchet")]
    assert nr["diff"][0] == pytest.approx(-1.0) and nr["significant"]
    assert ring["diff"][0] == pytest.approx(0.0) and not ring["significant"]
    assert d["n_tests"] == 4 and d["n_significant"] == 1 and set(d["pooled"]) == set(rungs.RECTIFICATION)
    md = lr.rectification_differences_markdown([d])
    assert "| 1 | r | c | no-ring | 5 | -1" in md and " *" in md.split("no-ring")[1].split("\n")[0]
    # the default metrics are the tilt, sink and loss, untouched by the measure's absence
    assert ls.paired_differences(table, "r", "c", 1.0, paired=True)["n_tests"] == 8
    # Ring against No-ring within a rung: one bed is not "Welch"; a bed on other grains is
    one = {("one", 1.0): {d: {0: dict(v[0])} for d, v in rich[("r", 1.0)].items()}}
    (rec,) = ls.rectification_summary(one)
    assert not rec["paired"] and "| one | 1 |" in lr.rectification_markdown([rec])
    rich[("r", 1.0)]["ring"][2]["bed"] = "sha256:elsewhere"
    (rec,) = ls.rectification_summary(rich)
    assert not rec["paired"] and "| r | 6 (Welch) |" in lr.rectification_markdown([rec])


def test_rungs_in_other_boxes_are_compared_unpaired():
    runs = ladder.runs()
    # fast's family (the stiffer and time-step runs re-settle fast's beds) against the other boxes
    assert ladder.shares_beds("strict@1s", "fast-4s@1s") and ladder.shares_beds("dt-25@1s", "fast-8s@8s")
    assert ladder.shares_beds("corner@8s", "spec-bed@1s")
    assert ladder.shares_beds("spec-bed-areal@1s", "spec-bed@1s")
    assert not ladder.shares_beds("spec-bed@1s", "fast-4s@1s")
    assert not ladder.shares_beds("box-20@1s", "spec-bed@1s")
    assert ladder.shares_beds("mine@1s", "fast-4s@1s")  # a rung not in the ladder: taken as paired
    fast_family = ladder.bed_family(runs["fast-4s"])
    for name, r in runs.items():  # same family = fast's deposited beds (same geometry, re-settled or not)
        own = ("dt-25-dep", "fast-rest", "fast-rest-4s", "kn-1.2e5-rest-4s")
        same = r.preset.bed == dem.get_preset("fast").bed and name not in own
        assert (ladder.bed_family(r) == fast_family) == same, name
    # a rung depositing its own beds of the same size (or settling them on) is another family
    assert not ladder.shares_beds("dt-25-dep@1s", "dt-25-kept@1s")
    assert not ladder.shares_beds("fast-rest@1s", "fast-1s@1s")
    assert not ladder.shares_beds("corner-rest@8s", "corner@8s")
    # "at rest" is the same kinetic energy per grain on both beds
    rest = {n: ladder.runs()[n].preset for n in ("fast-rest", "corner-rest")}
    per_grain = {n: p.bed_ke_threshold / p.bed.n_grains for n, p in rest.items()}
    assert per_grain["fast-rest"] == pytest.approx(per_grain["corner-rest"], rel=1e-12)
    assert rest["corner-rest"].bed.n_grains == dem.get_preset("paper").bed.n_grains
    # the stiff rungs over time: history kept, paired with a base prepared the same way
    from shake_env.bed_cache import bed_history

    for rich, cheap in (("strict-8s", "fast-kept-8s"), ("paper-2s", "spec-kept-2s")):
        assert bed_history(runs[rich].preset) == bed_history(runs[cheap].preset) == "kept"
        assert ladder.shares_beds(f"{rich}@1s", f"{cheap}@1s")
        assert runs[rich].duration == runs[cheap].duration
    assert runs["strict-8s"].preset.contact == dem.get_preset("strict").contact
    # stiffer contacts over time on beds at rest: fast-rest's beds, re-settled to the same rest
    kn_rest, fast_rest = runs["kn-1.2e5-rest-4s"].preset, runs["fast-rest-4s"].preset
    assert ladder.shares_beds("kn-1.2e5-rest-4s@4s", "fast-rest-4s@4s") and bed_history(kn_rest) == "kept"
    assert kn_rest.contact == dem.get_preset("fast-kn1.2e5").contact
    assert kn_rest.bed_ke_threshold == fast_rest.bed_ke_threshold and kn_rest.bed_from == fast_rest
    assert runs["paper-2s"].preset.contact == dem.get_preset("paper").contact
    assert runs["paper-2s"].preset.solver.dt == dem.get_preset("paper").solver.dt
    assert runs["fast-kept-8s"].preset == runs["fast-kept"].preset  # its first second is fast-kept
    # the same numbers, paired and unpaired: the unpaired interval is Welch's over all beds
    rich = {"a": [1.0, 2.0, 3.5, 2.5], "b": [5.0, 6.5, 6.0, 4.0]}
    cheap = {"a": [2.0, 2.5, 4.5, 3.0, 2.0], "b": [6.0, 7.5, 6.5, 5.5, 6.0]}
    table = {**_full_table(rich, "rich"), **_full_table(cheap, "cheap")}
    un = ls.paired_differences(table, "rich", "cheap", 1.0, paired=False)
    pa = ls.paired_differences(table, "rich", "cheap", 1.0)
    assert not un["paired"] and pa["paired"]
    rec = next(r for r in un["per_design"] if r["design"] == "a" and r["metric"] == "loss")
    ref = stats.ttest_ind(cheap["a"], rich["a"], equal_var=False).confidence_interval()
    assert rec["diff"][0] == pytest.approx(np.mean(cheap["a"]) - np.mean(rich["a"]))
    assert rec["diff"][1:] == pytest.approx((ref.low, ref.high))
    assert (rec["beds_cheap"], rec["beds_rich"]) == (5, 4)
    prec = next(r for r in pa["per_design"] if r["design"] == "a" and r["metric"] == "loss")
    assert prec["beds"] == 4  # paired: only the 4 beds both ran
    # pooled over designs, unpaired: the mean of the per-design differences, Welch-Satterthwaite
    m, lo, hi, n = un["pooled"]["loss"]
    diffs = [np.mean(cheap[d]) - np.mean(rich[d]) for d in "ab"]
    terms = [(np.var(x, ddof=1) / len(x), len(x) - 1) for d in "ab" for x in (cheap[d], rich[d])]
    se = np.sqrt(sum(v for v, _ in terms)) / 2
    df = sum(v for v, _ in terms) ** 2 / sum(v**2 / k for v, k in terms)
    assert n == 18 and m == pytest.approx(np.mean(diffs))
    assert (lo, hi) == pytest.approx((m - stats.t.ppf(0.975, df) * se, m + stats.t.ppf(0.975, df) * se))
    # what the report says of it
    md = lr.paired_markdown([un, pa])
    assert "independent (Welch)" in md and "| shared |" in md


def test_rows_on_other_grains_are_compared_unpaired():
    # the same seeds, but one rung's bed 2 was deposited elsewhere (another digest)
    rich = {"a": [1.0, 2.0, 3.5, 2.5], "b": [5.0, 6.5, 6.0, 4.0], "c": [9.0, 8.0, 9.5, 7.0]}
    cheap = {"a": [2.0, 2.5, 4.5, 3.0], "b": [6.0, 7.5, 6.5, 5.5], "c": [9.0, 9.5, 8.5, 8.0]}
    table = {**_full_table(rich, "rich"), **_full_table(cheap, "cheap")}
    for rung in ("rich", "cheap"):
        for by_seed in table[(rung, 1.0)].values():
            for s, v in by_seed.items():
                v["bed"] = f"sha256:{s}"
    assert ls.paired_differences(table, "rich", "cheap", 1.0)["paired"]
    assert ls.compare(table, "rich", "cheap", 1.0)["paired"]
    for by_seed in table[("cheap", 1.0)].values():
        by_seed[2]["bed"] = "sha256:elsewhere"
    assert ls.other_beds(table[("rich", 1.0)], table[("cheap", 1.0)]) == 3  # bed 2 of each design
    assert not ls.compare(table, "rich", "cheap", 1.0)["paired"]
    un = ls.paired_differences(table, "rich", "cheap", 1.0)
    assert not un["paired"] and un["other_beds"] == 3
    rec = next(r for r in un["per_design"] if r["design"] == "a" and r["metric"] == "loss")
    ref = stats.ttest_ind(cheap["a"], rich["a"], equal_var=False).confidence_interval()
    assert rec["diff"][1:] == pytest.approx((ref.low, ref.high))
    assert "other grains at the same seed in 3 runs (Welch)" in lr.paired_markdown([un])
    # within a rung: the two designs' rows of a seed on other grains -> Welch, not paired
    ring = {"ring": [3.0, 5.0, 4.0, 9.0], "no-ring": [1.0, 2.0, 2.5, 2.0]}
    t2 = _full_table(ring, "r1")
    t2[("r1", 1.0)]["ring"][3]["bed"] = "sha256:elsewhere"
    (rec,) = ls.contrast(t2)
    ref = stats.ttest_ind(ring["ring"], ring["no-ring"], equal_var=False).confidence_interval()
    assert not rec["paired"] and rec["loss"][1:] == pytest.approx((ref.low, ref.high))
    assert "4 (other grains: Welch)" in lr.contrast_markdown([rec])


def test_contrast_is_the_paired_difference_on_every_rung():
    ring = [3.0, 5.0, 4.0, 9.0]
    flat = [1.0, 2.0, 2.5, 2.0]
    table = {**_full_table({"ring": ring, "no-ring": flat}, "r1"), **_full_table({"ring": ring[:1],
                                                                                   "no-ring": flat}, "r2")}
    (rec,) = ls.contrast(table)  # r2 has one shared bed: left out
    d = np.subtract(ring, flat)
    ref = stats.t.interval(0.95, 3, loc=d.mean(), scale=stats.sem(d))
    assert rec["rung"] == "r1" and rec["beds"] == 4
    assert rec["max_tilt"][0] == pytest.approx(d.mean()) and rec["max_tilt"][1:] == pytest.approx(ref)


def test_interval_is_the_student_t_interval():
    x = [1.0, 2.0, 4.0, 7.0]
    m, lo, hi = interval(x)
    ref = stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))
    assert m == pytest.approx(3.5) and (lo, hi) == pytest.approx(ref)
    assert np.isnan(interval([1.0])[1])


def test_rung_values_and_toppling_analysis(tmp_path):
    t = np.linspace(0, 2, 101)
    back = 30.0 * np.sin(np.pi * t / 2)  # up to 30 deg at t = 1, back to 0
    fell = np.minimum(90.0 * t, 80.0)
    row = {"eval_id": "r/G1/x/s0", "toppled": 0.0, "status": "ok", "duration": 2.0}
    v = rungs.rung_values(row, {"t": t, "h_mm": t, "theta_deg": back}, 1.0)
    assert v["max_tilt"] == pytest.approx(30.0) and v["sink"] == pytest.approx(1.0)
    assert v["loss"] == pytest.approx(30 / 10 + 1 / 10)
    k = np.searchsorted(t, 80 / 90) + 1
    top = {
        "eval_id": "r/G1/y/s0",
        "toppled": 1.0,
        "topple_time_s": float(t[k - 1]),
        "status": "ok",
        "duration": 2.0,
        "max_tilt_deg": 80.0,
        "stop_tilt_deg": 80.0,
    }
    v = rungs.rung_values(top, {"t": t[:k], "h_mm": t[:k], "theta_deg": fell[:k]}, 2.0)
    assert v["toppled"] == 1.0 and v["abs_final_tilt"] == 90.0 and v["max_tilt"] == 90.0
    (tmp_path / "series").mkdir()
    rows = [row, top, {**top, "eval_id": "r/G1/z/s0", "max_tilt_deg": 40.0}]  # the last: stopped by a wall
    np.savez(tmp_path / "series" / "r__G1__x__s0.npz", t=t, h_mm=t, theta_deg=back)
    np.savez(tmp_path / "series" / "r__G1__y__s0.npz", t=t[:k], h_mm=t[:k], theta_deg=fell[:k])
    np.savez(tmp_path / "series" / "r__G1__z__s0.npz", t=t[:k], h_mm=t[:k], theta_deg=fell[:k] / 2)
    a = {r["angle"]: r for r in ls.toppling_analysis(rows, tmp_path / "series")}
    assert a[30]["passed"] == 2 and a[30]["came_back"] == 1  # the wall-stopped run is left out
    assert a[35]["passed"] == 1 and a[35]["came_back"] == 0
    assert ls.toppling_angle(list(a.values()), min_passed=1) == 35.0
    assert ls.toppling_angle(list(a.values()), min_passed=2) is None


def test_cli_errors(tmp_path, capsys):
    assert cli_main(["fidelity", "run", "--runs", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown runs" in capsys.readouterr().err
    bad_design = ["fidelity", "run", "--runs", "dt-25", "--designs", "ring,nope", "--out", str(tmp_path)]
    assert cli_main(bad_design) == 2
    assert "unknown designs ['nope']" in capsys.readouterr().err
    assert cli_main(["fidelity", "report", "--out", str(tmp_path / "empty")]) == 1
    assert cli_main(["fidelity", "digest", "--out", str(tmp_path / "empty")]) == 1
    assert "no results in" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli_main(["fidelity", "run", "--gammas", "0,1"])
    assert cli_main(["fidelity", "run", "--list"]) == 0
    assert "fast-4s" in capsys.readouterr().out


@pytest.mark.parametrize("preset_name,rung_name", [("fast-kn1.2e5", "kn-1.2e5-kept"),
                                                   ("fast-dt25", "dt-25-kept")])
def test_the_presets_are_the_ladders_kept_history_rungs(preset_name, rung_name):
    """``fast-kn1.2e5`` and the default ``fast-dt25`` are the ladder's kept-history rungs: same
    contact law, step, bed and shaking, and the same re-settled beds (equal cache keys)."""
    import dataclasses

    from shake_env.bed_cache import bed_base, bed_key

    preset, rung = dem.get_preset(preset_name), ladder.runs()[rung_name].preset
    differ = {f.name for f in dataclasses.fields(preset) if getattr(preset, f.name) != getattr(rung, f.name)}
    assert differ <= {"name", "description", "trades", "extra", "bed_history"}  # "kept" stated or not
    assert preset.resettle_history == rung.resettle_history == "kept"
    assert bed_key(preset.replace(name=rung.name)) == bed_key(rung)
    assert bed_base(preset) is dem.get_preset("fast")
    assert default_aspect_ratio_range(preset_name) == default_aspect_ratio_range("fast")


def test_the_check_preset_physics_is_the_stiffness_rung_on_wiped_beds():
    from shake_env.bed_cache import bed_key

    preset, rung = dem.get_preset("fast-kn1.2e5"), ladder.runs()["kn-1.2e5"].preset
    assert preset.contact == rung.contact and preset.solver == rung.solver and preset.bed == rung.bed
    assert bed_key(preset.replace(name=rung.name)) != bed_key(rung)  # other preparation, other beds
    assert preset.contact.kn == 10 * dem.get_preset("fast").contact.kn
    assert default_aspect_ratio_range("fast-kn1.2e5") == default_aspect_ratio_range("fast")


def test_rectification_reads_rows_stored_before_the_drive_columns():
    """A row stored before the drive columns (empty ``frequency``, ``ramp_periods``) reads 5 Hz, 1 period."""
    f = 5.0
    t = np.arange(0, 2.0 + 1e-9, 1 / (40 * f))
    theta = 2.0 * np.floor(t * f) + 5.0 * np.sin(2 * np.pi * f * t)  # a 2 deg step per period
    rot = {"t": t, "theta_deg": theta}
    new = {"frequency": 5.0, "ramp_periods": 1.0, "duration": 2.0}
    old = {"frequency": None, "ramp_periods": None, "duration": 2.0}
    a = rungs.rectification_at(new, {"rotation": rot}, 2.0)
    b = rungs.rectification_at(old, {"rotation": rot}, 2.0)
    assert a == b and a["ratchet"] == pytest.approx(2.0, abs=0.2)
    other = rungs.rectification_at({**new, "frequency": 2.5}, {"rotation": rot}, 2.0)
    assert other != a  # the stored frequency is read when there is one


def test_a_resumed_evaluation_keeps_the_digest_of_the_bed_it_started_from(tmp_path):
    ckpt = tmp_path / "checkpoints" / "run__G1__no-ring__s0.ckpt"
    calls = []

    def here():
        calls.append(1)
        return "sha256:here"

    assert ladder.started_digest(None, here) == "sha256:here"
    assert ladder.started_digest(ckpt, here) == "sha256:here"  # a start: written beside the checkpoint
    side = ckpt.with_suffix(".bed_digest")
    assert side.read_text() == "sha256:here\n"
    side.write_text("sha256:there\n")  # as written on the machine where the run started
    assert ladder.started_digest(ckpt, here) == "sha256:here"  # no checkpoint yet: a new start
    ckpt.write_bytes(b"x")
    side.write_text("sha256:there\n")
    n = len(calls)
    assert ladder.started_digest(ckpt, here) == "sha256:there" and len(calls) == n  # a resume


def test_the_progress_line_says_how_far_evaluations_in_flight_have_shaken(bed_cache, tmp_path, monkeypatch):
    from shake_env import checkpoint as ck

    folder = tmp_path / "checkpoints"
    sc = Scenario(name="s", gamma=1.0, duration=0.2)
    orig, n = ck.Writer.__call__, [0]

    def crash_at_ninth(self, sim):  # checkpoint eight times in the shaking, then crash as a stopped job would
        n[0] += ck.phase(self.state) == ck.SHAKE
        if n[0] == 9:
            raise RuntimeError("crash")
        orig(self, sim)

    monkeypatch.setattr(ck.Writer, "__call__", crash_at_ninth)
    with pytest.raises(RuntimeError, match="crash"):
        evaluate(Design.ring(), sc, seed=0, preset=TINY, cache_dir=bed_cache,
                 checkpoint=folder / "run__G1__ring__s0.ckpt", checkpoint_every=0.0)
    shaken = ck.describe(folder / "run__G1__ring__s0.ckpt")["shaken_s"]
    assert 0 < shaken < 0.2
    (folder / "run__G1__no-ring__s0.ckpt").write_bytes(b"damaged")  # unreadable: left out
    ids = ["run/G1/ring/s0", "run/G1/no-ring/s0", "run/G1/ring/s1"]  # s1: no checkpoint yet
    assert ladder.in_flight(folder, ids) == f"run/G1/ring/s0 {shaken:.1f}/0.2 s"
    assert ladder.in_flight(folder, ids, limit=0) == " (+1)"
    assert ladder.in_flight(tmp_path / "nowhere", ids) == ""
    import os
    import time

    stale = time.time() - 600
    os.utime(folder / "run__G1__ring__s0.ckpt", (stale, stale))  # an earlier stop's, still queued
    assert ladder.in_flight(folder, ids, since=stale + 1) == ""
    assert ladder.in_flight(folder, ids, since=stale) == f"run/G1/ring/s0 {shaken:.1f}/0.2 s"


def test_bed_conflicts_name_the_paired_runs_whose_rows_started_from_other_grains():
    other_box = dem.get_preset("fast")
    table = {n: ladder.Run(n, "time", TINY, 0.1) for n in ("a", "b", "d")}
    table["c"] = ladder.Run("c", "box", other_box, 0.1)
    comps = (("a@0.1s", "b@0.1s"), ("a@0.1s", "c@0.1s"))
    assert ladder.compared_with("a", comps) == {"a", "b", "c"} and ladder.compared_with("d", comps) == {"d"}

    def row(run, design, seed, digest):
        eid = ladder.eval_id(run, 1.0, design, seed)
        return {"eval_id": eid, "run": run, "seed": seed, "bed_digest": digest}

    rows = [row("b", "ring", 3, "sha256:there"), row("b", "ring", 2, "sha256:here"),
            row("c", "ring", 3, "sha256:box"), row("d", "ring", 3, "sha256:uncompared"),
            row("a", "ring", 3, ladder.UNVERIFIED + "x"), row("a", "no-ring", 3, "sha256:here")]
    eid = ladder.eval_id("a", 1.0, "no-ring", 3)
    conflicts = ladder.bed_conflicts(rows, eid, "a", 3, "sha256:here", table, comps)
    assert conflicts == [("b", "sha256:there")]  # not c (another box), d (not compared), a's own row
    assert ladder.bed_conflicts(rows, eid, "a", 2, "sha256:here", table, comps) == []
    rows.append(row("a", "ring", 3, "sha256:elsewhere"))  # the same run's other design
    assert ladder.bed_conflicts(rows, eid, "a", 3, "sha256:here", table, comps) == [
        ("a", "sha256:elsewhere"), ("b", "sha256:there")]
    assert ladder.bed_conflicts(rows, eid, "a", 3, ladder.UNVERIFIED + "y", table, comps) == []


def test_the_ladder_warns_when_an_evaluation_starts_from_other_grains_than_its_pair(bed_cache, tmp_path):
    table = {"short": ladder.Run("short", "time", TINY, 0.1)}
    out = tmp_path / "lad"
    # the Ring of bed 0 ran elsewhere, on another deposit of seed 0
    ResultsStore(out / "results.csv").append({"eval_id": "short/G1/ring/s0", "run": "short", "seed": 0,
                                              "design_label": "ring", "bed_digest": "sha256:elsewhere",
                                              "status": "ok"})
    kw = dict(gammas=(1.0,), seeds=[0], out=out, workers=0, cache_dir=bed_cache, progress=False,
              designs={"no-ring": Design.no_ring(), "ring": Design.ring()}, run_table=table)
    clash = r"short/G1/no-ring/s0 started from bed sha256:.*short \(sha256:elsewhere\)"
    with pytest.warns(RuntimeWarning, match=clash):
        assert ladder.run_ladder(["short"], **kw)["ok"] == 1


def test_a_bed_store_starts_a_run_continued_on_another_machine_from_the_same_grains(bed_cache, tmp_path):
    import shutil

    from shake_env.bed_cache import bed_path, load_bed

    table = {"short": ladder.Run("short", "time", TINY, 0.05)}
    out = tmp_path / "lad"
    kw = dict(gammas=(1.0,), seeds=[0], out=out, workers=0, progress=False, run_table=table,
              bed_store=out / "beds")
    first = ladder.run_ladder(["short"], cache_dir=bed_cache, designs={"no-ring": Design.no_ring()}, **kw)
    assert first["ok"] == 1
    here = bed_digest(TINY, 0, bed_cache)
    # another machine, whose cache holds other grains for seed 0 (seed 1's bed, under seed 0's name)
    other = tmp_path / "other-machine"
    load_bed(TINY, 1, bed_cache)
    src, dst = bed_path(TINY, 1, bed_cache), bed_path(TINY, 0, other)
    dst.parent.mkdir(parents=True)
    shutil.copy(src, dst)
    shutil.copy(src.with_suffix(".npz.sha256"), dst.with_suffix(".npz.sha256"))
    assert bed_digest(TINY, 0, other) != here
    with pytest.warns(RuntimeWarning, match="replaced by the bed store's"):
        assert ladder.run_ladder(["short"], cache_dir=other, designs={"ring": Design.ring()}, **kw)["ok"] == 1
    rows = ResultsStore(out / "results.csv").rows
    assert [r["bed_digest"] for r in rows] == [here, here]  # both designs started from the same grains
    assert "bed_store" not in rows[0]  # where things are on a machine is not what ran
    assert all("numpy" in r["machine"] and "numba" in r["machine"] for r in rows)  # where it ran is
