"""Checkpoints inside one evaluation: an interrupted, resumed run is the uninterrupted one bit for bit."""

from __future__ import annotations

import importlib
import json
import math
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

import dem
from shake_env import Design, Scenario, bed_cache, evaluate
from shake_env import checkpoint as ck

SHORT = Scenario(name="ckpt-short", gamma=1.0, duration=0.2)  # 10 h/theta and 40 rotation samples on tiny
LONG = Scenario(name="ckpt-long", gamma=1.0, duration=1.0)
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def beds(tmp_path_factory) -> str:
    d = tmp_path_factory.mktemp("ckpt_beds")
    bed_cache.prepare_beds(dem.get_preset("tiny"), (0,), d)
    return str(d)


def run(beds, scenario=SHORT, design=None, seed=0, **kw):
    return evaluate(design or Design.ring(), scenario, seed=seed, preset="tiny", cache_dir=beds, **kw)


@pytest.fixture(scope="module")
def reference(beds):
    return run(beds)


def assert_same(a, b):
    """Bitwise equal Results (wall_time_s apart)."""
    assert set(a.metrics) == set(b.metrics)
    for k in a.metrics:
        if k != "wall_time_s":
            assert np.array_equal(a.metrics[k], b.metrics[k], equal_nan=True), k
    for k in ("t", "h_mm", "theta_deg"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert set(a.rotation) == set(b.rotation) and a.rotation
    for k in a.rotation:
        assert np.array_equal(a.rotation[k], b.rotation[k]), k
    assert a.segment_torques == b.segment_torques
    assert a.reward == b.reward and a.reward_terms == b.reward_terms


def crash_after(monkeypatch, calls: int, phase: str = ck.SHAKE):
    """Make the checkpoint callback raise at its ``calls``-th call in ``phase``, before writing (a crash)."""
    orig, n = ck.Writer.__call__, [0]

    def call(self, sim):
        if ck.phase(self.state) == phase:
            n[0] += 1
            if n[0] == calls:
                raise RuntimeError("crash")
        orig(self, sim)

    monkeypatch.setattr(ck.Writer, "__call__", call)


def interrupted(beds, path, monkeypatch, calls=9, phase=ck.SHAKE, **kw):
    """Run until a crash at the ``calls``-th check step of ``phase``, checkpointing at each one before."""
    with monkeypatch.context() as m:
        crash_after(m, calls, phase)
        with pytest.raises(RuntimeError, match="crash"):
            run(beds, checkpoint=path, checkpoint_every=0.0, **kw)
    assert path.exists()


def test_crash_and_resume_is_bitwise_the_uninterrupted_run(beds, reference, tmp_path, monkeypatch):
    path = tmp_path / "sub" / "a.ckpt"
    interrupted(beds, path, monkeypatch, calls=9)
    samples = ck._read_raw(path)[0]["state"]["samples"]
    assert 0 < samples < len(reference.t) - 1
    interrupted(beds, path, monkeypatch, calls=17)  # resumed, crashed again further on
    assert ck._read_raw(path)[0]["state"]["samples"] > samples
    res = run(beds, checkpoint=path, checkpoint_every=0.0)
    assert_same(res, reference)
    assert not path.exists() and os.listdir(path.parent) == []  # deleted at the end, no temporary files
    assert_same(run(beds, checkpoint=path, checkpoint_every=3600.0), reference)  # a run never stopped


def release_calls(beds) -> list[int]:
    """The steps at which the release's checkpoint writer is called, in an uninterrupted run."""
    steps, orig = [], ck.Writer.__call__

    def call(self, sim):
        if ck.phase(self.state) == ck.RELEASE:
            steps.append(sim.step)
        orig(self, sim)

    with pytest.MonkeyPatch.context() as m:
        m.setattr(ck.Writer, "__call__", call)
        run(beds, checkpoint=Path(beds) / "probe.ckpt", checkpoint_every=3600.0)
    return steps


def test_a_run_stopped_while_the_building_settles_resumes_bitwise(beds, reference, tmp_path, monkeypatch):
    """The release is checkpointed too: stopped mid-way between two of its tests, or at the step
    where it ends, the resumed run settles at the same step and gives the uninterrupted Result."""
    monkeypatch.setattr(ck, "CHECK_STEPS", 1000)  # calls between the release's tests (every 0.01 s)
    steps = release_calls(beds)
    assert len(steps) > 8
    check = round(dem.get_preset("tiny").settle_check_interval / dem.get_preset("tiny").solver.dt)
    path = tmp_path / "r.ckpt"
    interrupted(beds, path, monkeypatch, calls=3, phase=ck.RELEASE)
    meta = ck._read_raw(path)[0]
    step0, at = meta["state"]["release_step0"], steps[1]  # written at the 2nd call, then crashed
    assert meta["state"]["phase"] == ck.RELEASE and (at - step0) % check != 0  # between two tests
    d = ck.describe(path)
    assert d["phase"] == ck.RELEASE and d["shaken_s"] == 0.0
    from studies.ladder import in_flight

    assert in_flight(tmp_path, ["r"]) == "r releasing"
    interrupted(beds, path, monkeypatch, calls=4, phase=ck.RELEASE)  # resumed, stopped again further on
    assert_same(run(beds, checkpoint=path, checkpoint_every=0.0), reference)
    # stopped at the first call of the shaking: the checkpoint is the release's last, at its end
    interrupted(beds, path, monkeypatch, calls=1)
    meta = ck._read_raw(path)[0]
    saved = ck.read(path, dem.get_preset("tiny"), meta["inputs"])
    assert saved.phase == ck.RELEASE and saved.sim.step == steps[-1]  # the release's last test step
    assert_same(run(beds, checkpoint=path), reference)
    assert not path.exists()


def test_the_checkpointed_release_tests_settling_as_dem_does(beds, tmp_path):
    """With a threshold every state meets, the release ends at dem's minimum time: both loops agree."""
    loose = dem.get_preset("tiny").replace(ke_threshold=1e9)
    sc = Scenario(name="ckpt-tick", gamma=1.0, duration=0.02)
    a = evaluate(Design.ring(), sc, seed=0, preset=loose, cache_dir=beds)
    b = evaluate(Design.ring(), sc, seed=0, preset=loose, cache_dir=beds, checkpoint=tmp_path / "t.ckpt")
    assert a.metrics["release_time_s"] == b.metrics["release_time_s"] < 0.05
    assert np.array_equal(a.theta_deg, b.theta_deg) and np.array_equal(a.h_mm, b.h_mm)


def test_a_signal_while_the_building_settles_writes_a_release_checkpoint(beds, reference, tmp_path,
                                                                         monkeypatch):
    path = tmp_path / "s.ckpt"
    orig, n = ck.Writer.__call__, [0]

    def call(self, sim):
        n[0] += 1
        if n[0] == 4:
            signal.raise_signal(signal.SIGINT)
        orig(self, sim)

    with monkeypatch.context() as m:
        m.setattr(ck.Writer, "__call__", call)
        with pytest.raises(KeyboardInterrupt):
            run(beds, checkpoint=path, checkpoint_every=3600.0)
    assert ck.phase(ck._read_raw(path)[0]["state"]) == ck.RELEASE
    assert_same(run(beds, checkpoint=path), reference)


def test_sigint_in_process_writes_and_raises_keyboard_interrupt(beds, reference, tmp_path, monkeypatch):
    path = tmp_path / "b.ckpt"
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    orig, n = ck.Writer.__call__, [0]

    def call(self, sim):
        n[0] += 1
        if n[0] == 12:
            signal.raise_signal(signal.SIGINT)  # the handler only sets the flag, answered below
            assert self.pending == signal.SIGINT and self.n_written == 0
        orig(self, sim)

    with monkeypatch.context() as m:
        m.setattr(ck.Writer, "__call__", call)
        with pytest.raises(KeyboardInterrupt):
            run(beds, checkpoint=path, checkpoint_every=3600.0)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    assert path.exists()
    assert_same(run(beds, checkpoint=path), reference)


SCRIPT = """
import sys
from shake_env import Design, Scenario, evaluate
evaluate(Design.ring(), Scenario(name="ckpt-long", gamma=1.0, duration=1.0), seed=0, preset="tiny",
         cache_dir=sys.argv[1], checkpoint=sys.argv[2], checkpoint_every=0.0)
print("finished")
"""


def samples_in(path: Path) -> int:
    """The h/theta samples a checkpoint holds (-1: no file yet)."""
    return ck._read_raw(path)[0]["state"]["samples"] if path.exists() else -1


def test_sigterm_in_a_subprocess_writes_a_checkpoint_that_resumes_bitwise(beds, tmp_path):
    path = tmp_path / "ckpts" / "long.ckpt"
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, beds, str(path)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 180
        while samples_in(path) < 5 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert path.exists(), f"no checkpoint appeared (rc {proc.poll()})"
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    assert "finished" not in out
    assert path.exists() and os.listdir(path.parent) == [path.name]
    assert 5 <= samples_in(path) < 50
    res = run(beds, LONG, checkpoint=path)
    assert not path.exists()
    assert_same(res, run(beds, LONG))


def test_a_checkpoint_of_other_inputs_or_another_engine_is_refused(beds, tmp_path, monkeypatch):
    path = tmp_path / "c.ckpt"
    interrupted(beds, path, monkeypatch, calls=3)
    data = path.read_bytes()
    with pytest.raises(ValueError, match=r"c\.ckpt.*other inputs.*seed: checkpoint 0, this call 1"):
        run(beds, seed=1, checkpoint=path)
    with pytest.raises(ck.CheckpointMismatch, match=r"design\.aspect_ratio"):
        run(beds, design=Design.ring().with_(aspect_ratio=1.5), checkpoint=path)
    with pytest.raises(ValueError, match=r"sample_rate"):
        run(beds, checkpoint=path, sample_rate=100.0)
    monkeypatch.setattr(dem, "ENGINE_HASH", "another-engine")
    with pytest.raises(ValueError, match=r"another engine \(ENGINE_HASH\)"):
        run(beds, checkpoint=path)
    assert path.read_bytes() == data  # left as it was
    with pytest.raises(ValueError, match="checkpoint_every"):
        run(beds, checkpoint=path, checkpoint_every=-1.0)


def test_a_damaged_checkpoint_warns_and_the_run_starts_over(beds, reference, tmp_path, monkeypatch):
    path = tmp_path / "d.ckpt"
    interrupted(beds, path, monkeypatch, calls=5)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # truncated
    with pytest.warns(RuntimeWarning, match=r"d\.ckpt is damaged.*starts over"):
        res = run(beds, checkpoint=path)
    assert_same(res, reference)
    assert not path.exists()
    with zipfile.ZipFile(path, "w") as z:  # a zip without the members
        z.writestr("meta.npy", b"")
    with pytest.warns(RuntimeWarning, match="damaged"):
        ck.read(path, dem.get_preset("tiny"), {})
    np.savez(path.with_suffix(".npz"), meta=np.array(json.dumps({"kind": ck.KIND, "format": 1})))
    path.with_suffix(".npz").replace(path)  # right kind, keys missing
    with pytest.warns(RuntimeWarning, match="lacks inputs"):
        assert ck.read(path, dem.get_preset("tiny"), {}) is None


def test_a_signal_that_meets_a_topple_resumes_to_the_toppled_result(beds, tmp_path, monkeypatch):
    ev = importlib.import_module("shake_env.stages")  # where the shaking looks for side walls

    def topple_at_third_sample(send: bool):
        n = [0]

        def touches(sim, b=0):
            n[0] += 1
            if n[0] == 3 and send:
                signal.raise_signal(signal.SIGINT)  # caught after the writer's last call: answered at the end
            return n[0] >= 3

        monkeypatch.setattr(ev, "touches_side_wall", touches)

    topple_at_third_sample(send=False)
    ref = run(beds)
    assert ref.metrics["toppled"] == 1.0
    path = tmp_path / "e.ckpt"
    topple_at_third_sample(send=True)
    with pytest.raises(KeyboardInterrupt):
        run(beds, checkpoint=path, checkpoint_every=3600.0)
    assert ck._read_raw(path)[0]["state"]["toppled_at"] == [ref.metrics["topple_time_s"]]
    monkeypatch.setattr(ev, "touches_side_wall", lambda sim, b=0: pytest.fail("resumed a toppled run"))
    assert_same(run(beds, checkpoint=path), ref)


def test_the_checkpoints_listing_says_how_far_each_evaluation_got(beds, tmp_path, monkeypatch, capsys):
    from shake_cli import main

    folder = tmp_path / "run" / "checkpoints"
    interrupted(beds, folder / "a.ckpt", monkeypatch, calls=9)
    d = ck.describe(folder / "a.ckpt")
    state = ck._read_raw(folder / "a.ckpt")[0]["state"]
    assert (d["preset"], d["seed"], d["scenario"], d["duration_s"]) == ("tiny", 0, "ckpt-short", 0.2)
    assert 0 < d["shaken_s"] < 0.2 and d["wall_s"] == state["wall_time_s"] and d["engine_ok"]
    (folder / "b.ckpt").write_bytes((folder / "a.ckpt").read_bytes()[:100])  # truncated
    assert main(["checkpoints", str(tmp_path / "run")]) == 1  # one cannot be resumed
    out = capsys.readouterr().out
    assert "2 evaluation(s) in flight" in out and "unreadable" in out and "engine ok" in out
    assert f"shaken {d['shaken_s']:.2f} of 0.2 s" in out
    from shake_cli.checkpoints import wall_left_s

    # written by a process that began shaking at the start: since = (its wall then, 0 s shaken)
    assert d["since_shaken_s"] == 0.0 and 0 <= d["since_wall_s"] < d["wall_s"]
    left = wall_left_s(d)  # this machine's pace: wall per second shaken since then x seconds to go
    pace = (d["wall_s"] - d["since_wall_s"]) / d["shaken_s"]
    assert left == pytest.approx(pace * (0.2 - d["shaken_s"])) and left > 0
    # resumed on a machine 3x slower: the pace since the resume counts, not the faster start's
    resumed = {**d, "since_wall_s": d["wall_s"] - 3 * pace * d["shaken_s"] / 2,
               "since_shaken_s": d["shaken_s"] / 2}
    assert wall_left_s(resumed) == pytest.approx(3 * left)
    old = {**d, "since_wall_s": math.nan, "since_shaken_s": math.nan}  # a file from before ``since``
    assert wall_left_s(old) == pytest.approx(d["wall_s"] * (0.2 - d["shaken_s"]) / d["shaken_s"])
    assert "left at that pace" in out
    assert wall_left_s({**d, "toppled": True}) == 0.0 and math.isnan(wall_left_s({**d, "shaken_s": 0.0}))
    (folder / "b.ckpt").unlink()
    monkeypatch.setattr(dem, "ENGINE_HASH", "another-engine")
    assert not ck.describe(folder / "a.ckpt")["engine_ok"]
    assert main(["checkpoints", str(folder / "a.ckpt")]) == 1
    assert "refused on resume" in capsys.readouterr().out
    assert main(["checkpoints", str(tmp_path / "nowhere")]) == 2
