"""The paper's load cases and its measured indices (Osman et al. 2015, section 5.2).

The rig was run with no load and with 1, 5 and 10 kg, horizontal and vertical
(:data:`LOAD_CASES`, :class:`LoadCase`), and Tables 2–4 print four indices of each
run (:data:`PAPER_INDICES`). Those numbers live only here, are looked up by
:func:`paper_indices` to be set beside ours, and are never used in a computation.

Both the load-case runs (:mod:`pneusid.loadcases`) and the Monte Carlo evaluation
over twin draws (:mod:`pneusid.montecarlo`) take their cases from here.
"""

from __future__ import annotations

from dataclasses import dataclass

from pneusid.constants import ORIENTATIONS

__all__ = [
    "PAPER_INDICES",
    "PAPER_TABLE2",
    "PAPER_TABLE3_HORIZONTAL",
    "PAPER_TABLE4_VERTICAL",
    "LOADS_KG",
    "LoadCase",
    "LOAD_CASES",
    "paper_indices",
]

#: The four indices of Tables 2–4, in the order the paper prints them.
PAPER_INDICES = ("settling_time_s", "rise_time_s", "steady_state_error_percent", "iae_mm_s")

#: Table 2: PFC-O simulation vs experiment, no load (settling s, rise s, ess %, IAE mm·s).
PAPER_TABLE2 = {
    "simulation": {"settling_time_s": 0.79, "rise_time_s": 0.57,
                   "steady_state_error_percent": 0.01, "iae_mm_s": 38.92},
    "experiment": {"settling_time_s": 1.12, "rise_time_s": 0.80,
                   "steady_state_error_percent": 0.12, "iae_mm_s": 44.90},
}
#: Table 3: experimental PFC-O with horizontal payloads, by load (kg).
PAPER_TABLE3_HORIZONTAL = {
    1.0: {"settling_time_s": 1.12, "rise_time_s": 0.85, "steady_state_error_percent": 0.62,
          "iae_mm_s": 55.60},
    5.0: {"settling_time_s": 1.15, "rise_time_s": 0.86, "steady_state_error_percent": 0.63,
          "iae_mm_s": 61.24},
    10.0: {"settling_time_s": 1.13, "rise_time_s": 0.92, "steady_state_error_percent": 0.79,
           "iae_mm_s": 62.10},
}
#: Table 4: experimental PFC-O with vertical payloads, by load (kg).
PAPER_TABLE4_VERTICAL = {
    1.0: {"settling_time_s": 1.16, "rise_time_s": 0.85, "steady_state_error_percent": 0.62,
          "iae_mm_s": 60.78},
    5.0: {"settling_time_s": 1.55, "rise_time_s": 1.02, "steady_state_error_percent": 0.96,
          "iae_mm_s": 74.63},
    10.0: {"settling_time_s": 3.45, "rise_time_s": 2.21, "steady_state_error_percent": 1.49,
           "iae_mm_s": 166.75},
}

#: The payloads of the paper's load tests, kg.
LOADS_KG = (0.0, 1.0, 5.0, 10.0)


@dataclass(frozen=True)
class LoadCase:
    """One load case: payload (kg) and mounting."""

    load_kg: float
    orientation: str

    def label(self) -> str:
        """Short text, e.g. ``"10 kg vertical"``."""
        return f"{self.load_kg:g} kg {self.orientation}"


#: The paper's eight cases: 0, 1, 5, 10 kg × horizontal, vertical (load-major).
LOAD_CASES = tuple(LoadCase(load, o) for load in LOADS_KG for o in ORIENTATIONS)


def paper_indices(load_kg: float, orientation: str) -> tuple[dict | None, str]:
    """The paper's indices for one load case, and which table they come from.

    No load, horizontal ↔ Table 2, experiment column (the paper's no-load run
    is on the horizontal rig, fig. 8a); 1/5/10 kg ↔ Tables 3 and 4. Other
    cases (e.g. no load vertical) have no paper number.

    Parameters
    ----------
    load_kg : float
        Payload (kg).
    orientation : {"horizontal", "vertical"}

    Returns
    -------
    (dict or None, str)
        The indices keyed as :data:`PAPER_INDICES` (None when the paper has
        none) and a short source text.

    Examples
    --------
    >>> paper_indices(10.0, "vertical")
    ({'settling_time_s': 3.45, 'rise_time_s': 2.21, 'steady_state_error_percent': 1.49, 'iae_mm_s': 166.75}, 'Table 4')
    >>> paper_indices(0.0, "vertical")
    (None, 'none')
    """
    load = float(load_kg)
    if load == 0.0 and orientation == "horizontal":
        return dict(PAPER_TABLE2["experiment"]), "Table 2 (experiment)"
    table, source = ((PAPER_TABLE3_HORIZONTAL, "Table 3") if orientation == "horizontal"
                     else (PAPER_TABLE4_VERTICAL, "Table 4"))
    if load in table:
        return dict(table[load]), source
    return None, "none"
