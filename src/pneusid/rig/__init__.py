"""Digital twin of the paper's pneumatic cylinder (Osman et al. 2015, section 2).

``Rig`` simulates the rig behind the :class:`Plant` interface a real DAQ adapter
would have (``reset``, ``step``, ``ts_s``); ``RigParameters`` holds every
physical parameter; :mod:`pneusid.rig.physics` the equations. Everything the
simulator produces is labelled ``simulated`` in its manifest entry.

``RigParameters()`` is the twin tuned to move like eq. (1) of the paper (the
simulator of version 1); :data:`PAPER_TWIN_FILE` (:func:`paper_twin`) is the
shipped twin calibrated to the paper's measured Tables 2–4
(:mod:`pneusid.calibration`), read and written as ``rig.json``
(:mod:`pneusid.rig.rigfile`).
``python -m pneusid.rig regenerate --out DIR`` rebuilds the shipped logs.
"""

from pneusid.rig.parameters import SIMULATOR_VERSION, RigParameters, parameters_hash
from pneusid.rig.rigfile import PAPER_TWIN_FILE, RigFile, paper_twin, read_rig, write_rig
from pneusid.rig.simulator import VALVE_MODES, Measurement, Plant, Rig, Trajectory

__all__ = [
    "Rig",
    "RigParameters",
    "Measurement",
    "Plant",
    "Trajectory",
    "parameters_hash",
    "SIMULATOR_VERSION",
    "VALVE_MODES",
    "PAPER_TWIN_FILE",
    "RigFile",
    "paper_twin",
    "read_rig",
    "write_rig",
]
