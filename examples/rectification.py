"""Does the flat body rectify while the Ring ratchets? One bed, both foundations, 2 s at Gamma = 1.

Prints each body's rectification measure (shake_env.rectification) and writes the study's
rotation figure (theta, Omega, torque about the centre of mass, the cell's x_w) for the first
second. The bed is deposited once and cached, so later runs skip it.
"""

import sys

import shake_env
from shake_env import Design
from shake_env.plots import plot_rotation
from shake_env.scenarios import Scenario

out = sys.argv[1] if len(sys.argv) > 1 else "runs/rectification.png"
scenario = Scenario(name="study-gamma-1.0-2s", gamma=1.0, duration=2.0)
rotations = {}
for name in ("no-ring", "ring"):
    res = shake_env.evaluate(Design.reference(name), scenario, seed=0, progress=True)
    m = res.metrics
    print(f"{name:8s} ratchet {m['ratchet_deg_per_period']:+.2f} deg/period "
          f"[{m['ratchet_lo']:+.2f}, {m['ratchet_hi']:+.2f}], rectified fraction "
          f"{m['rectified_fraction']:.2f} over {m['rectify_periods']:.0f} periods; max |tilt| "
          f"{m['max_tilt_deg']:.1f} deg")
    rotations[f"{name} (bed 0, {res.preset})"] = res.rotation
print("figure:", plot_rotation(rotations, out, t_max=1.0, title="Gamma = 1, f = 5 Hz"))
