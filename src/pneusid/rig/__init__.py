"""Digital twin of the paper's pneumatic cylinder (Osman et al. 2015, section 2).

``Rig`` simulates the rig behind the :class:`Plant` interface a real DAQ adapter
would have (``reset``, ``step``, ``ts_s``); ``RigParameters`` holds every
physical parameter; :mod:`pneusid.rig.physics` the equations. Everything the
simulator produces is labelled ``simulated`` in its manifest entry.
``python -m pneusid.rig regenerate --out DIR`` rebuilds the shipped logs.
"""

from pneusid.rig.parameters import RigParameters, parameters_hash
from pneusid.rig.simulator import SIMULATOR_VERSION, VALVE_MODES, Measurement, Plant, Rig

__all__ = [
    "Rig",
    "RigParameters",
    "Measurement",
    "Plant",
    "parameters_hash",
    "SIMULATOR_VERSION",
    "VALVE_MODES",
]
