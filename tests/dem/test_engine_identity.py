"""The engine's identity: ENGINE_HASH is the code's hash unless the code is declared bitwise equivalent.

A declaration (``dem.BITWISE_EQUIVALENT``) lets a faster kernel keep the settled beds,
checkpoints and stored rows of the engine it reproduces; the check here reruns the proof, the
traces of both force passes compared bit for bit against the declared revision.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import dem

REPO = Path(__file__).resolve().parents[2]


def test_engine_hash_is_the_code_or_its_declared_equivalent():
    if dem.CODE_HASH in dem.BITWISE_EQUIVALENT:
        engine, revision = dem.BITWISE_EQUIVALENT[dem.CODE_HASH]
        assert dem.ENGINE_HASH == engine != dem.CODE_HASH
        assert len(revision) == 40 and int(revision, 16) >= 0
    else:
        assert dem.ENGINE_HASH == dem.CODE_HASH
    assert len(dem.ENGINE_HASH) == 16


def _has_revision(rev: str) -> bool:
    if shutil.which("git") is None or not (REPO / ".git").exists():
        return False
    r = subprocess.run(["git", "-C", str(REPO), "cat-file", "-e", f"{rev}^{{commit}}"],
                       capture_output=True, check=False)
    return r.returncode == 0


def test_declared_equivalence_is_bitwise():
    if dem.CODE_HASH not in dem.BITWISE_EQUIVALENT:
        pytest.skip("this engine declares no equivalence: its identity is its own code hash")
    engine, revision = dem.BITWISE_EQUIVALENT[dem.CODE_HASH]
    if not _has_revision(revision):
        pytest.skip(f"revision {revision[:12]} of engine {engine} is not in this clone (shallow?)")
    r = subprocess.run([sys.executable, "-m", "dem.bench.ab", "check", revision, "WORKTREE"], cwd=REPO,
                       capture_output=True, text=True, check=False, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert r.stdout.count("bitwise identical") == 2, r.stdout[-3000:]
    assert "one-pass pair loop" in r.stdout and "compacted pair loop" in r.stdout
    # the declared revision is the engine named: its own ENGINE_HASH is the one kept
    assert f"[ab] {revision}: dem imported from" in r.stdout and f", engine {engine}\n" in r.stdout, \
        r.stdout[:2000]
