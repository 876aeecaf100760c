"""Physical parameters of the simulated rig, in one frozen, validated dataclass.

The defaults describe the cylinder of Osman et al. (2015), section 2: 200 mm
stroke, about 120 N of usable force, chamber 2 held at 0.6 MPa by a regulator,
chamber 1 filled from a 0.6 MPa supply by valve 1 and exhausted by valve 2.
Where the paper gives no figure, the value is a typical catalogue one for a
40 mm-bore miniature-valve rig and was calibrated so that the simulated rig
moves like eq. (1) of the paper (see ``tests/test_rig.py``).

Sign and pressure conventions
-----------------------------
Pressures given here are *gauge* (relative to atmosphere), as the paper quotes
them ("0.6 MPa"). The force of eq. (17), F = P1·A1 − P2·A2, is then exactly the
net pneumatic force on the piston: in absolute pressures it reads
P1a·A1 − P2a·A2 − Patm·(A1 − A2), the last term being the atmosphere acting on
the rod's cross-section. With chamber 1 empty (P1 = 0 gauge) F = −P2·A2 ≈ −633 N
(figs. 16–17 start near −600 N); with chamber 1 at supply F = P·(A1 − A2) =
P·A_rod ≈ 121 N: that is the "usable force" of the paper, the largest push the
rod can deliver against a load.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass

from pneusid import _validate as v
from pneusid.constants import STROKE_MM, TS_S
from pneusid.errors import ParameterTypeError, RigParameterError

__all__ = ["SIMULATOR_VERSION", "RigParameters", "parameters_hash"]

#: Version of the physics; bump on any change that alters simulated data.
#: 2: a horizontal payload adds friction (``payload_friction_n_per_n``); with
#: that coefficient at 0 the rig is exactly version 1. Kept beside the
#: parameters it is recorded with (rig files, simulated runs' manifests).
SIMULATOR_VERSION = "pneusid.rig/2"


# (field name) -> (lower, upper, lower_inclusive, upper_inclusive, description).
# One table, so the message of every error names the field, its range and the value.
_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "stroke_mm": (1.0, 5000.0, True, True),
    "bore_mm": (1.0, 500.0, True, True),
    "rod_mm": (0.0, 500.0, False, True),
    "supply_pressure_mpa": (0.0, 2.0, False, True),
    "chamber2_pressure_mpa": (0.0, 2.0, True, True),
    "atmospheric_pressure_kpa": (50.0, 120.0, True, True),
    "supply_temperature_k": (200.0, 400.0, True, True),
    "dead_volume_cm3": (0.0, 1e4, False, True),
    "piston_mass_kg": (0.0, 100.0, False, True),
    "inlet_conductance_dm3_s_bar": (0.0, 100.0, False, True),
    "inlet_critical_ratio": (0.0, 1.0, True, False),
    "outlet_conductance_dm3_s_bar": (0.0, 100.0, False, True),
    "outlet_critical_ratio": (0.0, 1.0, True, False),
    "laminar_ratio": (0.0, 1.0, False, False),
    "valve_open_time_constant_ms": (0.0, 1000.0, False, True),
    "valve_close_time_constant_ms": (0.0, 1000.0, False, True),
    "polytropic_inflow": (1.0, 1.4, True, True),
    "polytropic_outflow": (1.0, 1.4, True, True),
    "polytropic_volume": (1.0, 1.4, True, True),
    "coulomb_friction_n": (0.0, 1e4, True, True),
    "static_friction_n": (0.0, 1e4, True, True),
    "stribeck_velocity_mm_s": (0.0, 1e4, False, True),
    "viscous_friction_n_s_m": (0.0, 1e5, True, True),
    "payload_friction_n_per_n": (0.0, 2.0, True, True),
    "leakage_kg_s_mpa": (0.0, 1.0, True, True),
    "gravity_m_s2": (0.0, 20.0, True, True),
    "position_resolution_mm": (0.0, 10.0, True, True),
    "pressure_noise_kpa": (0.0, 100.0, True, True),
    "pressure_full_scale_mpa": (0.0, 10.0, False, True),
    "daq_bits": (1, 32, True, True),
    "carrier_hz": (0.0, 1e5, False, True),
    "substeps": (1, 1000, True, True),
    "ts_s": (0.0, 10.0, False, True),
}

_INTEGER_FIELDS = ("daq_bits", "substeps")

# Fields added after simulator version 1, with the value at which the physics is
# exactly that of version 1 (see RigParameters.canonical_json).
_NEUTRAL_SINCE_V1 = {"payload_friction_n_per_n": 0.0}


@dataclass(frozen=True)
class RigParameters:
    """Every physical and numerical parameter of the simulated rig.

    Validated on construction: a value outside its physical range raises
    :class:`~pneusid.errors.RigParameterError` naming the field, the range and
    the value. All pressures are gauge (see the module docstring).

    Parameters
    ----------
    stroke_mm : float
        Cylinder stroke; end stops at 0 and ``stroke_mm`` (paper: 200 mm).
    bore_mm, rod_mm : float
        Piston and rod diameters. A1 = π bore²/4 (chamber 1, cap side),
        A2 = A1 − π rod²/4 (chamber 2, rod side). 40/16 mm gives
        F(P1 = 0) = −P2·A2 ≈ −633 N and usable force P·A_rod ≈ 121 N.
    supply_pressure_mpa : float
        Supply of valve 1 (gauge; paper: 0.6 MPa).
    chamber2_pressure_mpa : float
        Chamber 2, held by an ideal regulator (gauge; paper: 0.6 MPa).
    atmospheric_pressure_kpa : float
        Exhaust and ambient pressure (absolute).
    supply_temperature_k : float
        Temperature of the supply air; the chamber flow terms use it too.
    dead_volume_cm3 : float
        Chamber-1 volume at position 0 (ports, valve bodies, cushion).
    piston_mass_kg : float
        Moving mass without payload (piston + rod + carriage).
    inlet_conductance_dm3_s_bar, inlet_critical_ratio : float
        ISO 6358 sonic conductance C and critical pressure ratio b of valve 1.
    outlet_conductance_dm3_s_bar, outlet_critical_ratio : float
        The same for valve 2 (chamber 1 → atmosphere).
    laminar_ratio : float
        Pressure ratio above which the flow is taken laminar (linear in Δp),
        as in ISO 6358-1:2013; keeps the flow's slope finite at Δp → 0.
    valve_open_time_constant_ms, valve_close_time_constant_ms : float
        First-order lag of the valve opening (0..1) toward its command.
    polytropic_inflow, polytropic_outflow, polytropic_volume : float
        The α coefficients of Richer & Hurmuzlu (2000), eq. (12): 1 is
        isothermal, 1.4 adiabatic; they recommend ≈ k, ≈ 1 and ≈ 1.2.
    coulomb_friction_n, static_friction_n, stribeck_velocity_mm_s,
    viscous_friction_n_s_m : float
        Friction F_f(v) = sgn(v)·[Fc + (Fs − Fc)·exp(−(v/vs)²)] + σ·v
        (Stribeck curve, Armstrong-Hélouvry et al. 1994), with a stiction
        state (Karnopp 1985). ``static_friction_n`` must be ≥ the Coulomb level.
    payload_friction_n_per_n : float
        Friction a horizontal payload adds per newton of its weight (a
        dimensionless coefficient, N of friction per N of weight on the
        slide): its carriage presses on the guide, so Fc and Fs both grow by
        μ·m_load·g (Amontons-Coulomb). A vertical payload hangs on the rod,
        its weight acts along the axis and adds none. The payload's inertia
        is in the moving mass (``piston_mass_kg + load_kg``) in both
        mountings. 0 (the default) is the rig of simulator version 1.
    leakage_kg_s_mpa : float
        Laminar leak of chamber 1 to atmosphere, mass flow per MPa of gauge
        pressure (valve seats, fittings).
    gravity_m_s2 : float
        Used for vertical mounting (the rod lifts the load when extending).
    position_resolution_mm : float
        Optical encoder pitch (paper: 0.01 mm); 0 disables quantisation.
    pressure_noise_kpa : float
        Standard deviation of the pressure sensor's white noise.
    pressure_full_scale_mpa, daq_bits : float, int
        Pressure sensor span (0..full scale) on a ``daq_bits`` analog input
        (NI PCI-6221: 16 bits); the reading is quantised to span / 2**bits.
    carrier_hz : float
        Frequency of the 8-bit PWM sawtooth carrier (``switching`` mode). The
        default, 100 Hz, is one carrier period per sample, as a PWM module
        updated at the control rate gives.
    substeps : int
        Fixed integrator sub-steps per sample (per sample, not per segment).
    ts_s : float
        Sampling time (paper: 0.01 s).

    Raises
    ------
    pneusid.errors.ParameterError
        A field is not a finite number or is outside its range (the message
        names the field, the range and the value).
    pneusid.errors.ParameterTypeError
        A field is not a number (an integer field: not an integer).
    RigParameterError
        Two fields disagree (rod not thinner than bore; static below Coulomb
        friction).

    Examples
    --------
    >>> p = RigParameters()
    >>> round(p.area1_m2 * 1e6, 1), round(p.area2_m2 * 1e6, 1)
    (1256.6, 1055.6)
    >>> RigParameters(piston_mass_kg=-1.0)
    Traceback (most recent call last):
    ...
    pneusid.errors.ParameterError: RigParameters.piston_mass_kg must be a finite number > 0 and <= 100; got -1.0
    """

    stroke_mm: float = STROKE_MM
    bore_mm: float = 40.0
    rod_mm: float = 16.0
    supply_pressure_mpa: float = 0.6
    chamber2_pressure_mpa: float = 0.6
    atmospheric_pressure_kpa: float = 101.325
    supply_temperature_k: float = 293.15
    dead_volume_cm3: float = 10.0
    piston_mass_kg: float = 0.35
    inlet_conductance_dm3_s_bar: float = 0.283
    inlet_critical_ratio: float = 0.30
    outlet_conductance_dm3_s_bar: float = 0.257
    outlet_critical_ratio: float = 0.30
    laminar_ratio: float = 0.995
    valve_open_time_constant_ms: float = 2.0
    valve_close_time_constant_ms: float = 2.0
    polytropic_inflow: float = 1.4
    polytropic_outflow: float = 1.0
    polytropic_volume: float = 1.2
    coulomb_friction_n: float = 8.0
    static_friction_n: float = 14.0
    stribeck_velocity_mm_s: float = 5.0
    viscous_friction_n_s_m: float = 150.0
    payload_friction_n_per_n: float = 0.0
    leakage_kg_s_mpa: float = 4.6e-6
    gravity_m_s2: float = 9.81
    position_resolution_mm: float = 0.01
    pressure_noise_kpa: float = 0.5
    pressure_full_scale_mpa: float = 1.0
    daq_bits: int = 16
    carrier_hz: float = 100.0
    substeps: int = 10
    ts_s: float = TS_S

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            # Converted: 40 and 40.0 must hash alike (parameters_hash).
            object.__setattr__(self, field.name, _check_field(field.name, getattr(self, field.name)))
        if not self.rod_mm < self.bore_mm:
            raise RigParameterError(
                f"RigParameters.rod_mm must be smaller than bore_mm={self.bore_mm!r}; "
                f"got {self.rod_mm!r}"
            )
        if self.static_friction_n < self.coulomb_friction_n:
            raise RigParameterError(
                "RigParameters.static_friction_n must be >= coulomb_friction_n="
                f"{self.coulomb_friction_n!r}; got {self.static_friction_n!r}"
            )

    # Derived quantities (SI), so the physics reads without unit conversions.
    @property
    def area1_m2(self) -> float:
        """Piston area on the chamber-1 (cap) side, m²."""
        return math.pi * (self.bore_mm * 1e-3) ** 2 / 4.0

    @property
    def area2_m2(self) -> float:
        """Annular piston area on the chamber-2 (rod) side, m²."""
        return self.area1_m2 - math.pi * (self.rod_mm * 1e-3) ** 2 / 4.0

    @property
    def usable_force_n(self) -> float:
        """Largest push, chamber 1 at supply: P_s·A1 − P2·A2 (eq. 17), N."""
        return 1e6 * (self.supply_pressure_mpa * self.area1_m2
                      - self.chamber2_pressure_mpa * self.area2_m2)

    def to_dict(self) -> dict[str, float | int]:
        """All fields as a plain dict (JSON-ready)."""
        return dataclasses.asdict(self)

    def canonical_json(self) -> str:
        """Canonical JSON of the fields: sorted keys, no spaces, ``repr`` floats.

        A field added after simulator version 1 is left out while it holds
        the value that makes the physics that of version 1
        (``_NEUTRAL_SINCE_V1``), so a version-1 parameter set keeps the hash
        its shipped logs recorded.
        """
        fields = {k: v for k, v in self.to_dict().items()
                  if not (k in _NEUTRAL_SINCE_V1 and v == _NEUTRAL_SINCE_V1[k])}
        return json.dumps(fields, sort_keys=True, separators=(",", ":"))


def parameters_hash(params: RigParameters) -> str:
    """Hex SHA-256 of :meth:`RigParameters.canonical_json` (log provenance).

    Examples
    --------
    >>> len(parameters_hash(RigParameters()))
    64
    >>> parameters_hash(RigParameters()) == parameters_hash(RigParameters(bore_mm=41.0))
    False
    """
    return hashlib.sha256(params.canonical_json().encode("utf-8")).hexdigest()


def _check_field(name: str, value: object) -> float | int:
    """Check one field against its type and the range in ``_RANGES``; return it converted."""
    lo, hi, lo_in, hi_in = _RANGES[name]
    label = f"RigParameters.{name}"
    if name in _INTEGER_FIELDS:
        if isinstance(value, float):  # 10.0 is not a count of sub-steps
            raise ParameterTypeError(f"{label} must be an integer; got {v.describe(value)}")
        return v.integer(value, label, minimum=lo, maximum=hi)
    return v.real(value, label, minimum=lo, maximum=hi, include_minimum=lo_in,
                   include_maximum=hi_in)
