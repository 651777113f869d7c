import multiprocessing as mp
import shutil
import warnings

import numpy as np
import pytest

import dem
from shake_env import bed_cache

TINY = dem.get_preset("tiny")


def test_cache_folder_precedence(monkeypatch, tmp_path):
    monkeypatch.setenv("SHAKE_ENV_CACHE", str(tmp_path / "from_env"))
    assert bed_cache.cache_root() == tmp_path / "from_env"
    assert bed_cache.cache_root(tmp_path / "kw") == tmp_path / "kw"
    monkeypatch.delenv("SHAKE_ENV_CACHE")
    assert bed_cache.cache_root().parts[-3:] == (".cache", "shake_env", "beds")


def test_key_follows_parameters():
    other = TINY.replace(**{"bed.n_grains": 299})
    assert bed_cache.bed_key(TINY) != bed_cache.bed_key(other)
    assert bed_cache.bed_key(TINY) == bed_cache.bed_key(dem.get_preset("tiny"))
    with pytest.raises(ValueError, match="seed"):
        bed_cache.bed_path(TINY, -1)


def test_loaded_beds_are_independent_and_identical(tiny_cache):
    a = bed_cache.load_bed(TINY, 0, tiny_cache)
    b = bed_cache.load_bed(TINY, 0, tiny_cache)
    np.testing.assert_array_equal(a.pos, b.pos)
    a.pos[0, 0] += 1.0
    assert a.pos[0, 0] != b.pos[0, 0]
    assert bed_cache.is_cached(TINY, 0, tiny_cache)
    assert a.kinetic_energy() < TINY.ke_threshold


def _copy_bed(tiny_cache, tmp_path):
    src = bed_cache.bed_path(TINY, 0, tiny_cache)
    dst = bed_cache.bed_path(TINY, 0, tmp_path)
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(src, dst)
    shutil.copy(src.with_suffix(".npz.sha256"), dst.with_suffix(".npz.sha256"))
    return src, dst


def test_corrupt_file_is_detected_and_rebuilt(tiny_cache, tmp_path):
    _src, dst = _copy_bed(tiny_cache, tmp_path)
    data = bytearray(dst.read_bytes())
    data[len(data) // 2] ^= 0xFF
    dst.write_bytes(bytes(data))
    assert not bed_cache.is_cached(TINY, 0, tmp_path)
    with pytest.warns(RuntimeWarning, match="bad cached bed"):
        sim = bed_cache.load_bed(TINY, 0, tmp_path)
    assert bed_cache.is_cached(TINY, 0, tmp_path)
    ref = bed_cache.load_bed(TINY, 0, tiny_cache)
    for name in ("pos", "vel", "omega", "whist", "nl_start"):      # rebuilt bit for bit
        np.testing.assert_array_equal(getattr(sim, name), getattr(ref, name))
    m = int(ref.nl_start[-1])  # neighbour buffers past the active part are scratch
    np.testing.assert_array_equal(sim.nl_hist[:m], ref.nl_hist[:m])


def test_mismatched_snapshot_is_not_used(tiny_cache, tmp_path):
    # a valid snapshot with a valid sidecar, but of other parameters, under this key's name
    src, dst = _copy_bed(tiny_cache, tmp_path)
    other = TINY.replace(**{"contact.mu": 0.5})
    sim = dem.load_snapshot(src, TINY.contact, TINY.bed, TINY.solver)
    sim.contact = other.contact
    bed_cache.store_bed(sim, dst)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        good = bed_cache.load_bed(TINY, 0, tmp_path)
    assert any("other parameters" in str(x.message) for x in w)
    assert good.contact == TINY.contact and bed_cache.is_cached(TINY, 0, tmp_path)
    np.testing.assert_array_equal(good.pos, bed_cache.load_bed(TINY, 0, tiny_cache).pos)


def _worker(args):
    cache, seed = args
    sim = bed_cache.load_bed(dem.get_preset("tiny"), seed, cache)
    return sim.pos.tobytes()


def test_concurrent_workers_fill_the_cache_safely(tmp_path):
    ctx = mp.get_context("spawn")
    with ctx.Pool(2) as pool:
        out = pool.map(_worker, [(str(tmp_path), 2), (str(tmp_path), 2)])
    assert out[0] == out[1]
    assert bed_cache.is_cached(TINY, 2, tmp_path)
    assert [p.name for p in tmp_path.iterdir() if p.suffix == ".tmp"] == []
