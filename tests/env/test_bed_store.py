"""The bed store: deposited and re-settled beds kept with the results, for the same grains anywhere.

Another machine is a second cache folder; "other grains" are another seed's bed put under the
first seed's name (what another CPU's deposit of the same seed looks like to the cache).
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

import dem
from shake_env import bed_cache, bed_store

TINY = dem.get_preset("tiny")
KEPT = TINY.replace(name="tiny-kept", bed_from=TINY)  # re-settles TINY's beds


def _other_grains(tiny_cache, cache) -> None:
    """Put tiny seed 1's bed into ``cache`` under seed 0's name: another machine's deposit of seed 0."""
    src, dst = bed_cache.bed_path(TINY, 1, tiny_cache), bed_cache.bed_path(TINY, 0, cache)
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(src, dst)
    shutil.copy(src.with_suffix(".npz.sha256"), dst.with_suffix(".npz.sha256"))


def test_first_use_keeps_this_machines_bed_and_another_machine_starts_from_it(tiny_cache, tmp_path):
    store, other = tmp_path / "beds", tmp_path / "other-machine"
    here = bed_cache.bed_digest(TINY, 0, tiny_cache)
    assert bed_store.use_stored(TINY, 0, store, tiny_cache) == here
    kept = bed_store.stored_path(TINY, 0, store)
    assert kept.read_bytes() == bed_cache.bed_path(TINY, 0, tiny_cache).read_bytes()
    _other_grains(tiny_cache, other)
    assert bed_cache.bed_digest(TINY, 0, other) != here  # that machine deposited other grains
    with pytest.warns(RuntimeWarning, match=r"replaced by the bed store's .*other grains"):
        got = bed_store.use_stored(TINY, 0, store, other)
    assert got == here == bed_cache.bed_digest(TINY, 0, other)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the cache now holds the store's file: nothing to say
        assert bed_store.use_stored(TINY, 0, store, other) == here


def test_a_resettled_bed_follows_its_replaced_base(tiny_cache, tmp_path):
    store, other = tmp_path / "beds", tmp_path / "other-machine"
    bed_store.use_stored(TINY, 0, store, tiny_cache)
    _other_grains(tiny_cache, other)
    stale = bed_cache.load_bed(KEPT, 0, other)  # re-settled from the other grains
    assert bed_cache.is_cached(KEPT, 0, other)
    with pytest.warns(RuntimeWarning) as seen:
        bed_store.use_stored(KEPT, 0, store, other)  # the deposit replaced, then the re-settle redone
    said = " ".join(str(w.message) for w in seen)
    assert "replaced by the bed store's" in said and "another base bed" in said
    assert bed_cache.is_cached(KEPT, 0, other)
    fresh = bed_cache.load_bed(KEPT, 0, other)
    ref = bed_cache.load_bed(KEPT, 0, tiny_cache)  # re-settled from the store's grains on "this machine"
    assert not np.array_equal(fresh.pos, stale.pos)
    np.testing.assert_array_equal(fresh.pos, ref.pos)
    np.testing.assert_array_equal(fresh.vel, ref.vel)
    assert bed_store.stored_path(KEPT, 0, store) == bed_store.stored_path(TINY, 0, store)


def _stored_resettled(store):
    return store / bed_cache.bed_path(KEPT, 0, store).name


def test_a_resettled_bed_travels_in_the_store(tiny_cache, tmp_path, monkeypatch):
    """The store keeps the re-settled bed too: another machine takes it instead of re-settling."""
    store, other = tmp_path / "beds", tmp_path / "other-machine"
    bed_store.use_stored(KEPT, 0, store, tiny_cache)
    kept = _stored_resettled(store)
    here = bed_cache.bed_path(KEPT, 0, tiny_cache)
    for suffix in ("", ".sha256", ".base"):  # the snapshot, its sidecar and the base it came from
        assert Path(f"{kept}{suffix}").read_bytes() == Path(f"{here}{suffix}").read_bytes()

    def no_resettle(*args, **kwargs):
        raise AssertionError("re-settled although the store has the bed")

    monkeypatch.setattr(dem, "resettle", no_resettle)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an empty cache: nothing replaced, nothing to say
        bed_store.use_stored(KEPT, 0, store, other)
    assert bed_cache.is_cached(KEPT, 0, other)
    assert bed_cache.bed_path(KEPT, 0, other).read_bytes() == here.read_bytes()


def test_a_resettled_bed_of_another_base_is_made_again(tiny_cache, tmp_path):
    store = tmp_path / "beds"
    bed_store.use_stored(KEPT, 0, store, tiny_cache)
    rec = bed_cache._base_record(_stored_resettled(store))
    rec.write_text("0" * 64 + "\n")  # as if re-settled from a deposit the store no longer holds
    with pytest.warns(RuntimeWarning, match="re-settled from another base bed"):
        bed_store.use_stored(KEPT, 0, store, tiny_cache)
    assert rec.read_text().strip() == bed_cache.file_hash(TINY, 0, tiny_cache)


def test_a_damaged_resettled_store_file_is_refused(tiny_cache, tmp_path):
    store = tmp_path / "beds"
    bed_store.use_stored(KEPT, 0, store, tiny_cache)
    kept = _stored_resettled(store)
    data = bytearray(kept.read_bytes())
    data[len(data) // 2] ^= 0xFF
    kept.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"bed store file .* is damaged"):
        bed_store.use_stored(KEPT, 0, store, tiny_cache)


def test_a_damaged_store_file_is_refused(tiny_cache, tmp_path):
    store = tmp_path / "beds"
    bed_store.use_stored(TINY, 0, store, tiny_cache)
    kept = bed_store.stored_path(TINY, 0, store)
    data = bytearray(kept.read_bytes())
    data[len(data) // 2] ^= 0xFF
    kept.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"bed store file .* is damaged"):
        bed_store.use_stored(TINY, 0, store, tiny_cache)


def test_written_files_are_as_readable_as_the_umask_allows(tiny_cache, tmp_path):
    """Atomic writes (temporary file, rename) give the mode ``open()`` would, not mkstemp's 0600."""
    import os
    import stat

    old = os.umask(0o022)
    try:
        store = tmp_path / "beds"
        bed_store.use_stored(TINY, 0, store, tiny_cache)
        snap = dem.save_snapshot(dem.load_snapshot(bed_cache.bed_path(TINY, 0, tiny_cache), TINY.contact,
                                                   TINY.bed, TINY.solver), tmp_path / "snap.npz")
        written = [*store.iterdir(), snap]
        assert dem.default_file_mode() == 0o644
        for f in written:
            assert stat.S_IMODE(f.stat().st_mode) == 0o644, f
    finally:
        os.umask(old)
