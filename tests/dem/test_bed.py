"""A settled ``tiny`` bed: packing, overlaps, effective density, hydrostatic stress.

Measured on ``prepare_bed(get_preset("tiny"), 0)`` (300 grains, r in [1, 1.5] mm, 10 cm box,
kn = 4e3 N/m): packing fraction 0.822 (interior, ``observe.packing_fraction``), effective
density 589 kg/m^3 (study: 566), largest overlap at rest 0.09 % of the radius (the largest
seen during deposition: 3.3 %). Frictional (mu = 0.3) polydisperse disks jam between random
loose packing (~0.76-0.80) and random close packing (~0.84-0.85); the band below is
[0.76, 0.86].

The grains are nearly elastic (e = 0.99999), so at the preset's settling threshold (1e-7 J,
the study's value) the bed still rings: the instantaneous floor load swings by tens of
percent and only its time average is the weight (``test_prepared_bed_carries_its_weight``).
Static laws are checked on the bed settled on to KE < 1e-9 J (fixture ``tiny_bed_at_rest``).

Stress: ``-sigma_zz`` from ``observe.stress_field`` (slab-thickness convention d_mean, like
rho_eff) in 6 horizontal layers over the central 8 cm; fitted against depth it grows at
0.97 rho_eff g (surface 1.6 mm below the 99th-percentile surface); single layers scatter by
~20 % (the floor layer reads low, as Love-Weber averages do next to a wall); the side-wall friction
carries < 1 % of the weight at this aspect ratio, so no Janssen correction is needed.
"""

from __future__ import annotations

import numpy as np
import pytest

from dem import observe as ob

G = 9.81


def weight_on_floor(sim) -> float:
    c = ob.contacts(sim)
    return float(c.fn[c.j == ob.WALL_FLOOR].sum() / (sim.mass[: sim.n_grains].sum() * G))


def test_packing_fraction_and_effective_density(tiny_bed):
    sim, _ = tiny_bed
    phi = ob.packing_fraction(sim)
    rho = ob.effective_density(sim)
    print(f"packing fraction {phi:.3f}, effective density {rho:.0f} kg/m^3, bed height "
          f"{ob.bed_height(sim) * 1e3:.1f} mm")
    assert 0.76 <= phi <= 0.86
    assert 566 * 0.9 <= rho <= 566 * 1.1
    # rho_eff = phi * <4/3 pi r^3> / (<pi r^2> <2 r>) * rho_grain: the two observables agree
    r = sim.radius[: sim.n_grains]
    ratio = np.mean(r**3) * 4 / 3 / (np.mean(r**2) * 2 * np.mean(r))
    assert rho == pytest.approx(phi * ratio * sim.bed.density, rel=0.03)


def test_overlaps_small_at_rest(tiny_bed):
    sim, preset = tiny_bed
    ovr = ob.max_overlap_ratio(sim)
    print(f"largest overlap at rest {ovr:.2%} of the radius; largest seen {sim.max_overlap_seen:.2%}")
    assert ovr < 0.01
    assert sim.max_overlap_seen < preset.solver.max_overlap_ratio
    assert sim.kinetic_energy() < preset.ke_threshold


def test_prepared_bed_carries_its_weight(tiny_bed):
    """Momentum balance: averaged over its residual elastic ringing, the floor carries the
    bed's weight. The grains are nearly elastic (e = 0.99999), so at KE ~ 1e-7 J the
    instantaneous floor load still oscillates by tens of percent (0.88-1.39 seen for seed 0);
    its time average over ~50 ms (many ringing periods) must be the weight."""
    sim, _ = tiny_bed
    loads = []
    sim.advance(duration=0.05, callback=lambda s: loads.append(weight_on_floor(s)), every=500)
    print(f"floor load / weight: mean {np.mean(loads):.3f}, range {min(loads):.2f}-{max(loads):.2f}")
    assert np.mean(loads) == pytest.approx(1.0, abs=0.06)


def test_bed_at_rest_carries_its_weight(tiny_bed_at_rest):
    sim, _ = tiny_bed_at_rest
    c = ob.contacts(sim)
    side = np.abs(c.ft[(c.j == ob.WALL_LEFT) | (c.j == ob.WALL_RIGHT)]).sum()
    w = sim.mass[: sim.n_grains].sum() * G
    print(f"floor carries {weight_on_floor(sim):.3f} of the weight, side-wall friction {side / w:.3f}")
    assert weight_on_floor(sim) == pytest.approx(1.0, abs=0.1)
    assert side / w < 0.05


def test_vertical_stress_grows_hydrostatically(tiny_bed_at_rest):
    sim, _ = tiny_bed_at_rest
    h = ob.bed_height(sim)
    rho = ob.effective_density(sim)
    nz = 6
    s = ob.stress_field(sim, 1, nz, extent=(0.01, 0.09, 0.0, h))
    zc = (np.arange(nz) + 0.5) * h / nz
    szz = -s[:, 0, 1, 1]
    slope, intercept = np.polyfit(h - zc[:-1], szz[:-1], 1)  # top layer is only partly filled
    print(f"-sigma_zz by layer (Pa): {np.round(szz, 1)}; slope {slope:.0f} Pa/m = "
          f"{slope / (rho * G):.3f} rho_eff g, surface offset {-intercept / slope * 1e3:.1f} mm")
    assert szz[:2].min() > szz[3:].max()  # deeper, more weight above (layers are noisy)
    assert 0.8 <= slope / (rho * G) <= 1.1
