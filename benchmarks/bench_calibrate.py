"""Wall time of one grey-box calibration: 4 parameters on two 70 s logs.

The calibration round trip: two continuous-step identification logs (70 s
each, 0 kg horizontal and 10 kg vertical, as the shipped ones) of a twin whose
Coulomb friction is 1.5x, whose valve conductances are 0.8x and whose dead
volume is 1.3x the defaults, calibrated back from the defaults with
``pneusid.calibration.calibrate`` (3 starts: the defaults, then two
Latin-hypercube points). Target: under 60 s on the project's 2-core machine.
There is no peer calibration tool in the dependencies to time against; the
reference is the target itself. Prints the time, the estimates and their
errors against the truth (in % and in standard deviations).

Run: ``.venv/bin/python benchmarks/bench_calibrate.py``
"""

from __future__ import annotations

import dataclasses
import time

from pneusid.rig import Rig, RigParameters
from pneusid.calibration import calibrate
from pneusid.rig.experiments import planned_excitation

TARGET_S = 60.0
STARTS = 3
FACTORS = {"coulomb_friction_n": 1.5, "inlet_conductance_dm3_s_bar": 0.8,
           "outlet_conductance_dm3_s_bar": 0.8, "dead_volume_cm3": 1.3}


def main() -> None:
    base = RigParameters()
    truth = dataclasses.replace(base, **{k: getattr(base, k) * f for k, f in FACTORS.items()})
    logs = []
    for i, (load, orientation) in enumerate([(0.0, "horizontal"), (10.0, "vertical")]):
        u = planned_excitation(Rig(truth, seed=41 + i), 7000, seed=41 + i, load_kg=load,
                               orientation=orientation)
        logs.append(Rig(truth, seed=41 + i).run(u, kind="identification", run_id=f"bench_{i}",
                                                position_mm=100.0, load_kg=load,
                                                orientation=orientation))
    t0 = time.perf_counter()
    res = calibrate(logs, parameters=list(FACTORS), starts=STARTS)
    wall = time.perf_counter() - t0
    print(f"calibrate: {len(FACTORS)} parameters, 2 logs x 70 s, {STARTS} starts: {wall:.1f} s "
          f"(target < {TARGET_S:g} s) {'OK' if wall < TARGET_S else 'ABOVE TARGET'}")
    print(f"  per start: " + ", ".join(f"{s:.1f} s ({n} iterations)" for s, n in
                                       zip(res.starts["seconds"], res.starts["iterations"])))
    for name, est, sd in zip(res.names, res.estimates, res.standard_deviations):
        t = getattr(truth, name)
        print(f"  {name:30s} truth {t:9.5g}  estimate {est:9.5g} ± {sd:.2g}  "
              f"error {100 * (est / t - 1):+.3f} % = {(est - t) / sd:+.2f} SD")


if __name__ == "__main__":
    main()
