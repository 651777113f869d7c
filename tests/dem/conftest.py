"""Shared fixtures of the DEM tests: one settled ``tiny`` bed per session, as snapshots.

Tests get fresh copies by loading the snapshots, so no test sees another's changes.
"""

from __future__ import annotations

import pytest

import dem


@pytest.fixture(scope="session")
def tiny_bed_files(tmp_path_factory):
    """``prepare_bed(tiny, seed=0)`` saved as is (``"prepared"``) and after settling on to
    KE < 1e-9 J (``"rest"``); see test_bed.py for why the second is needed for static laws.
    """
    preset = dem.get_preset("tiny")
    sim = dem.prepare_bed(preset, 0)
    folder = tmp_path_factory.mktemp("tiny_bed")
    prepared = dem.save_snapshot(sim, folder / "prepared.npz")
    dem.settle(sim, 1e-9, 1.0, 0.01, what="bed at rest")
    rest = dem.save_snapshot(sim, folder / "rest.npz")
    return preset, {"prepared": prepared, "rest": rest}


@pytest.fixture
def tiny_bed(tiny_bed_files):
    """A fresh copy of the prepared tiny bed, and its preset."""
    preset, files = tiny_bed_files
    return dem.load_snapshot(files["prepared"], preset.contact, preset.bed, preset.solver), preset


@pytest.fixture
def tiny_bed_at_rest(tiny_bed_files):
    """A fresh copy of the tiny bed settled to KE < 1e-9 J, and its preset."""
    preset, files = tiny_bed_files
    return dem.load_snapshot(files["rest"], preset.contact, preset.bed, preset.solver), preset
