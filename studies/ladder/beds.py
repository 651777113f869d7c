"""Which beds the ladder's runs start from, and which stored rows they pair with.

Runs of one bed family (:func:`bed_family`) start from the same deposited beds, seed for seed
(:func:`shares_beds`), unless a seed was deposited on another machine, whose grains differ
(docs/physics.md, Determinism). Each evaluation records the digest of the bed it started from
(:func:`started_digest`, kept beside its checkpoint across a resume); :func:`bed_conflicts`
finds the stored rows it will not pair with, and :func:`backfill_bed_digests` gives rows stored
without a digest this machine's, where their bed is this machine's to the last bit.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from agents.folder_lock import FolderLock
from agents.store import ResultsStore
from dem import observe as ob
from shake_env import bed_cache
from shake_env.bed_cache import bed_key, root_preset

from .catalogue import COMPARISONS, Run, runs


def bed_family(run: Run) -> str:
    """The bed cache key of the preset that deposits a run's beds (following ``bed_from``).

    Runs with the same family start from the same deposited beds, seed for seed (the stiffer
    and time-step runs re-settle ``fast``'s: the same grains); runs of different families
    (another box) have independent beds.
    """
    return bed_key(root_preset(run.preset))


def shares_beds(rung_a: str, rung_b: str, run_table: dict[str, Run] | None = None) -> bool:
    """Whether two rungs (``<run>@<t>s``) ran on the same beds, seed for seed.

    True when both runs have the same :func:`bed_family`, so their differences can be paired;
    a rung whose run is not in the table (a test's or a user's own) is taken as sharing its beds.
    """
    table = runs() if run_table is None else run_table
    ra, rb = (table.get(r.split("@")[0]) for r in (rung_a, rung_b))
    return ra is None or rb is None or bed_family(ra) == bed_family(rb)


def _digest_file(ckpt: Path) -> Path:
    return Path(ckpt).with_suffix(".bed_digest")


def started_digest(ckpt: Path | None, compute) -> str:
    """The ``bed_digest`` of the bed an evaluation started from, kept beside its checkpoint.

    A checkpoint can resume on another machine, whose bed cache deposits other grains for the
    same seed (docs/physics.md, Determinism): the digest of the bed the run *started* from is
    written to ``<checkpoint>.bed_digest`` when it starts and read back when it resumes.
    ``compute()`` gives the digest here (and is not called on a resume).
    """
    if ckpt is None:
        return compute()
    side = _digest_file(ckpt)
    if Path(ckpt).exists() and side.exists():
        return side.read_text().strip()
    digest = compute()
    side.parent.mkdir(parents=True, exist_ok=True)
    side.write_text(digest + "\n")
    return digest


UNVERIFIED = "unverified:"
"""Prefix of the ``bed_digest`` that :func:`backfill_bed_digests` gives rows it cannot tie to a bed here."""


def compared_with(run: str, comparisons=COMPARISONS) -> set[str]:
    """``run`` and the runs it is compared with in ``comparisons`` (rungs ``<run>@<t>s``)."""
    out = {run}
    for a, b in comparisons:
        ra, rb = a.split("@")[0], b.split("@")[0]
        if run in (ra, rb):
            out |= {ra, rb}
    return out


def bed_conflicts(rows: Iterable[dict[str, Any]], eid: str, run: str, seed: int, digest: str,
                  run_table: dict[str, Run] | None = None, comparisons=COMPARISONS) -> list[tuple[str, str]]:
    """The runs paired with ``run`` whose stored rows of bed ``seed`` started from other grains.

    ``rows`` are results rows (``run``, ``seed``, ``bed_digest``); ``digest`` is the bed that
    evaluation ``eid`` of ``run`` started from. ``run``'s own other designs and the runs of
    its bed family it is compared with (:func:`compared_with`) pair bed for bed only where
    the digests are equal (:func:`studies.ladder_stats.other_beds`): a seed deposited on
    another machine can hold other grains, and then every comparison between the two falls
    back to Welch's test. Returns sorted ``[(other run, its digest)]``; rows without a
    verified digest and ``eid``'s own are left out.
    """
    table = runs() if run_table is None else run_table
    if run not in table or not digest or digest.startswith(UNVERIFIED):
        return []
    family = bed_family(table[run])
    partners = {r for r in compared_with(run, comparisons) if r in table and bed_family(table[r]) == family}
    found = set()
    for r in rows:
        theirs = str(r.get("bed_digest") or "")
        if (r.get("run") in partners and r.get("eval_id") != eid and theirs and theirs != digest
                and not theirs.startswith(UNVERIFIED) and r.get("seed") is not None
                and int(r["seed"]) == int(seed)):
            found.add((r["run"], theirs))
    return sorted(found)


def _warn_bed_conflicts(rows, eid: str, run: str, seed: int, digest: str, table, warned: set) -> None:
    """Warn once per (run, seed) that evaluation ``eid`` will not pair with runs on other grains."""
    if (run, seed) in warned:
        return
    clash = bed_conflicts(rows, eid, run, seed, digest, table)
    if not clash:
        return
    warned.add((run, seed))
    others = ", ".join(f"{o} ({d})" for o, d in clash)
    warnings.warn(
        f"{eid} started from bed {digest}, but bed {seed} of {others} started from other grains "
        "(deposited on another machine): their differences will not pair on this bed, and the "
        "report compares these runs by Welch's test. To keep them paired, run a bed seed that "
        "none of them has run, for all of them, on one machine.",
        RuntimeWarning,
        stacklevel=3,
    )


def backfill_bed_digests(out: str | Path, cache_dir=None, run_table: dict[str, Run] | None = None,
                         progress: bool = True) -> dict[str, int]:
    """Give the rows of ``<out>/results.csv`` stored without a ``bed_digest`` one; returns counts.

    A bed seed does not name the same grains on every machine (deposition is chaotic and
    round-off differs between CPUs), so a row made elsewhere may not be on this machine's bed.
    A row gets this machine's :func:`shake_env.bed_cache.bed_digest` only where its run's bed
    here (built if needed: a stiff rung re-settles for minutes) has the row's
    ``bed_effective_density`` to the last bit. Otherwise it gets
    ``unverified:<that density>``: equal only for rows of the same run and seed made from one
    bed elsewhere, so those still pair with each other (the Ring and the No-ring of one rung)
    and with nothing else. Rows of runs not in the table are left alone.

    Raises:
        FolderBusy: another process is writing to ``out`` (:mod:`agents.folder_lock`).
    """
    table = runs() if run_table is None else run_table
    with FolderLock(out):  # before the results file is read: it is rewritten at the end
        store = ResultsStore(Path(out) / "results.csv")
        todo = [r for r in store.rows if not r.get("bed_digest") and r.get("run") in table]
        counts = {"verified": 0, "unverified": 0, "skipped": len(store.rows) - len(todo)}
        here: dict[tuple[str, int], tuple[float, str]] = {}
        changes: dict[str, dict[str, str]] = {}
        bar = None
        if progress:
            bar = tqdm(total=len(todo), desc="bed digests", unit="row")
        for row in sorted(todo, key=lambda r: (r["run"], int(r["seed"]))):
            key = (row["run"], int(row["seed"]))
            if key not in here:
                preset = table[row["run"]].preset
                rho = float(ob.effective_density(bed_cache.load_bed(preset, key[1], cache_dir)))
                here[key] = (rho, bed_cache.bed_digest(preset, key[1], cache_dir))
            rho, digest = here[key]
            stored = row.get("bed_effective_density")
            if stored is not None and float(stored) == rho:
                changes[row["eval_id"]] = {"bed_digest": digest}
                counts["verified"] += 1
            else:
                mark = "none" if stored is None else repr(float(stored))
                changes[row["eval_id"]] = {"bed_digest": UNVERIFIED + mark}
                counts["unverified"] += 1
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        if changes:
            store.update(changes)  # one rewrite of the file, not one per row
        return counts
