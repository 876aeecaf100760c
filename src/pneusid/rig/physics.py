"""The equations of the simulated rig, integrated with plain Python floats.

The model follows Richer & Hurmuzlu (2000), "A high performance pneumatic force
actuator system: Part I -- Nonlinear mathematical model", ASME J. Dyn. Syst.
Meas. Control 122(3):416-425, reduced to the paper's configuration (Osman et al.
2015, section 2): only chamber 1 is valved; chamber 2 is held at a constant
pressure by a regulator (taken ideal). State: rod position x (m), velocity v
(m/s), chamber-1 absolute pressure p (Pa), openings a1, a2 (0..1) of valve 1
(inlet, supply → chamber 1) and valve 2 (outlet, chamber 1 → atmosphere), and a
stiction flag.

Equations (all SI, gauge pressure ``p − p_atm`` in the force)::

    V(x)  = V0 + A1 x                                           chamber volume
    dp/dt = (R T_s / V) (α_in ṁ_in − α_out ṁ_out) − α p A1 v / V     [R&H eq. 12]
    ṁ_in  = a1 · q(p_s, p),   ṁ_out = a2 · q(p, p_atm) + k_leak (p − p_atm)
    q(p_u, p_d) = C ρ0 p_u √(T0/T_u) φ(p_d/p_u)                 [ISO 6358-1]
        φ(r) = 1                                 r ≤ b   (choked)
        φ(r) = √(1 − ((r − b)/(1 − b))²)         b < r ≤ r_lam (subsonic)
        φ(r) = φ(r_lam) (1 − r)/(1 − r_lam)      r > r_lam (laminar, ISO 6358-1:2013)
    da_i/dt = (c_i − a_i)/τ,  τ = τ_open if c_i > a_i else τ_close    valve lag
    m dv/dt = (p − p_atm) A1 − P2 A2 − m g [vertical] − F_f(v)          eq. (17)
    m = m_piston + m_load                              payload inertia, both mountings
    F_f(v) = sgn(v)[Fc + (Fs − Fc) exp(−(v/vs)²)] + σ v                 Stribeck
    Fc, Fs += μ_load m_load g   [horizontal: the payload's weight on the slide]
    stick (Karnopp 1985): v = 0 stays 0 while |applied force| ≤ Fs
    end stops at 0 and L: x clamped, the velocity into the stop set to 0 (inelastic)
    reverse flow: both valves are direct-acting normally-closed 2/2 poppet valves
        seated by their inlet pressure; a reversed pressure difference lifts the
        poppet, so each passes back flow like a check valve whatever its command
        (chamber 1 above supply → back to the supply through valve 1; below
        atmosphere → air drawn in through valve 2). This bounds P1 to
        [atmosphere, supply] up to the pressure drop of that back flow.

Integration: a fixed step dt = Ts/substeps, semi-implicit (symplectic) Euler --
velocity first (viscous term implicit), then position with the new velocity,
then pressure with the new position and velocity; the valve lag is integrated
exactly for a command held over the step. Pure-Python floats and ``math``:
for a five-number state a NumPy call costs more than the arithmetic.

Two implementations of the sub-step exist, on purpose: :meth:`_Model.advance`
here (Python floats: one rig 1000× real time in the DAQ-shaped loop of
:class:`pneusid.rig.Rig`) and :class:`pneusid.rig.batch.BatchRig` (NumPy over
scenarios, for Monte Carlo). They share the derived constants (``_Model`` and
:meth:`_Model.substep_constants`) and write the same IEEE operations in the
same order, so they agree bit for bit (``tests/test_rig_batch.py`` pins them
together). Only correctly rounded functions are used for that reason:
``math.sqrt`` (IEEE 754 requires it correctly rounded, as ``numpy.sqrt``), not
``x ** 0.5`` (C ``pow``, which is not); ``math.exp`` is not correctly rounded
either and NumPy's own SIMD ``exp`` differs from it in the last bit, so the
batched twin calls ``math.exp`` itself where the Stribeck term needs it.
"""

from __future__ import annotations

import math

from pneusid.rig.parameters import RigParameters

__all__ = [
    "GAS_CONSTANT_J_KG_K",
    "ANR_DENSITY_KG_M3",
    "ANR_TEMPERATURE_K",
    "iso6358_flow_kg_s",
    "stribeck_friction_n",
]

#: Specific gas constant of dry air.
GAS_CONSTANT_J_KG_K = 287.05
#: ISO 8778 standard reference atmosphere (ANR): 20 °C, 100 kPa, 65 % RH.
ANR_DENSITY_KG_M3 = 1.185
ANR_TEMPERATURE_K = 293.15

# ISO 6358 quotes C in dm³/(s·bar); 1 dm³/(s·bar) = 1e-3 m³ / (1e5 Pa · s).
_DM3_S_BAR = 1e-8
# A valve whose opening is below this passes no flow (saves the sqrt).
_CLOSED = 1e-9
# An opening this close to its command is snapped onto it (saves the lag update).
_SETTLED = 1e-12


def iso6358_flow_kg_s(
    p_up_pa: float,
    p_down_pa: float,
    *,
    conductance_dm3_s_bar: float,
    critical_ratio: float,
    laminar_ratio: float = 0.995,
    temperature_k: float = ANR_TEMPERATURE_K,
) -> float:
    """Mass flow through a pneumatic component by the ISO 6358 law.

    ``q = C ρ0 p_u √(T0/T_u) φ(p_d/p_u)`` with the sonic/subsonic φ of
    ISO 6358-1:1989 and, above ``laminar_ratio``, the linear (laminar) region of
    ISO 6358-1:2013 which keeps dq/dp finite as Δp → 0. Flow from `p_down_pa`
    back to `p_up_pa` (when it is the higher) comes out negative.

    Parameters
    ----------
    p_up_pa, p_down_pa : float
        Absolute pressures on the nominal upstream and downstream side, Pa.
    conductance_dm3_s_bar : float, keyword-only
        Sonic conductance C, dm³/(s·bar) (ANR).
    critical_ratio : float, keyword-only
        Critical pressure ratio b, 0 ≤ b < 1.
    laminar_ratio : float, keyword-only
        Ratio p_d/p_u above which the flow is linear in Δp.
    temperature_k : float, keyword-only
        Upstream temperature T_u.

    Returns
    -------
    float
        Mass flow, kg/s (positive from `p_up_pa` to `p_down_pa`).

    Examples
    --------
    Choked flow is proportional to the upstream pressure and does not depend
    on the downstream one:

    >>> q = iso6358_flow_kg_s(7e5, 1e5, conductance_dm3_s_bar=0.3, critical_ratio=0.3)
    >>> round(q * 1e3, 4)
    2.4885
    >>> q == iso6358_flow_kg_s(7e5, 2e5, conductance_dm3_s_bar=0.3, critical_ratio=0.3)
    True
    >>> iso6358_flow_kg_s(5e5, 5e5, conductance_dm3_s_bar=0.3, critical_ratio=0.3)
    0.0
    """
    return _flow(p_up_pa, p_down_pa, conductance_dm3_s_bar * _DM3_S_BAR * ANR_DENSITY_KG_M3
                 * math.sqrt(ANR_TEMPERATURE_K / temperature_k), critical_ratio, laminar_ratio,
                 _phi(laminar_ratio, critical_ratio))


def stribeck_friction_n(
    velocity_m_s: float,
    *,
    coulomb_n: float,
    static_n: float,
    stribeck_m_s: float,
    viscous_n_s_m: float,
) -> float:
    """Friction force while sliding: Coulomb + Stribeck + viscous.

    ``F_f(v) = sgn(v) [Fc + (Fs − Fc) exp(−(v/vs)²)] + σ v`` (Armstrong-Hélouvry,
    Dupont & Canudas de Wit 1994, eq. 4). At v = 0 the rig is in its stiction
    state instead (see :class:`pneusid.rig.Rig`); this returns 0 there.

    Parameters
    ----------
    velocity_m_s : float
        Sliding velocity, m/s.
    coulomb_n, static_n : float, keyword-only
        Coulomb level Fc and breakaway (static) level Fs, N.
    stribeck_m_s : float, keyword-only
        Stribeck velocity vs, m/s.
    viscous_n_s_m : float, keyword-only
        Viscous coefficient σ, N·s/m.

    Returns
    -------
    float
        Friction force opposing the motion (same sign as the velocity), N.

    Examples
    --------
    >>> kw = dict(coulomb_n=8.0, static_n=14.0, stribeck_m_s=0.005, viscous_n_s_m=60.0)
    >>> round(stribeck_friction_n(1e-6, **kw), 3), round(stribeck_friction_n(-0.1, **kw), 3)
    (14.0, -14.0)
    """
    if velocity_m_s == 0.0:
        return 0.0
    s = velocity_m_s / stribeck_m_s
    level = coulomb_n + (static_n - coulomb_n) * math.exp(-s * s)
    return math.copysign(level, velocity_m_s) + viscous_n_s_m * velocity_m_s


def _phi(r: float, b: float) -> float:
    """Subsonic flow function of ISO 6358-1 at pressure ratio r (b < r ≤ 1)."""
    s = (r - b) / (1.0 - b)
    return math.sqrt(max(0.0, 1.0 - s * s))


def _flow(p_up: float, p_down: float, k: float, b: float, r_lam: float, phi_lam: float) -> float:
    """ISO 6358 mass flow with the gain ``k = C ρ0 √(T0/T)`` folded in (signed)."""
    if p_down > p_up:
        return -_flow(p_down, p_up, k, b, r_lam, phi_lam)
    r = p_down / p_up
    if r <= b:
        return k * p_up
    if r <= r_lam:
        s = (r - b) / (1.0 - b)
        return k * p_up * math.sqrt(1.0 - s * s)
    return k * p_up * phi_lam * (1.0 - r) / (1.0 - r_lam)


class _Model:
    """Pre-computed constants and the fixed-step integrator (private).

    One instance per (parameters, load, orientation); :meth:`advance` moves the
    state over an interval in which both valve commands are constant.
    """

    __slots__ = (
        "A1", "A2", "V0", "L", "m", "f_gravity", "f_chamber2", "patm", "ps", "RT",
        "a_in", "a_out", "a_vol", "k1", "b1", "k2", "b2", "r_lam", "phi1", "phi2",
        "tau_open", "tau_close", "Fc", "Fs", "vs", "sigma", "k_leak", "_dt_cached", "_constants",
    )

    def __init__(self, params: RigParameters, *, load_kg: float, vertical: bool) -> None:
        p = params
        self.A1 = p.area1_m2
        self.A2 = p.area2_m2
        self.V0 = p.dead_volume_cm3 * 1e-6
        self.L = p.stroke_mm * 1e-3
        self.m = p.piston_mass_kg + load_kg
        # The rod lifts the load when it extends: gravity pulls toward x = 0.
        self.f_gravity = -self.m * p.gravity_m_s2 if vertical else 0.0
        self.f_chamber2 = p.chamber2_pressure_mpa * 1e6 * self.A2
        self.patm = p.atmospheric_pressure_kpa * 1e3
        self.ps = self.patm + p.supply_pressure_mpa * 1e6
        self.RT = GAS_CONSTANT_J_KG_K * p.supply_temperature_k
        self.a_in = p.polytropic_inflow
        self.a_out = p.polytropic_outflow
        self.a_vol = p.polytropic_volume
        t_corr = math.sqrt(ANR_TEMPERATURE_K / p.supply_temperature_k)
        self.k1 = p.inlet_conductance_dm3_s_bar * _DM3_S_BAR * ANR_DENSITY_KG_M3 * t_corr
        self.k2 = p.outlet_conductance_dm3_s_bar * _DM3_S_BAR * ANR_DENSITY_KG_M3 * t_corr
        self.b1 = p.inlet_critical_ratio
        self.b2 = p.outlet_critical_ratio
        self.r_lam = p.laminar_ratio
        self.phi1 = _phi(p.laminar_ratio, self.b1)
        self.phi2 = _phi(p.laminar_ratio, self.b2)
        self.tau_open = p.valve_open_time_constant_ms * 1e-3
        self.tau_close = p.valve_close_time_constant_ms * 1e-3
        # A horizontal payload's weight presses its carriage on the slide and
        # adds μ·m_load·g to the Coulomb and breakaway levels (Amontons); a
        # vertical one hangs on the rod and loads the guide with nothing.
        f_payload = 0.0 if vertical else p.payload_friction_n_per_n * load_kg * p.gravity_m_s2
        self.Fc = p.coulomb_friction_n + f_payload
        self.Fs = p.static_friction_n + f_payload
        self.vs = p.stribeck_velocity_mm_s * 1e-3
        self.sigma = p.viscous_friction_n_s_m
        self.k_leak = p.leakage_kg_s_mpa * 1e-6
        self._dt_cached = math.nan  # substep_constants' cache (NaN equals no dt)
        self._constants = (0.0, 0.0, 0.0, 0.0)

    def applied_force_n(self, x: float, p: float) -> float:
        """Pneumatic (eq. 17, gauge) + gravity force on the moving mass, N."""
        return (p - self.patm) * self.A1 - self.f_chamber2 + self.f_gravity

    def balance_pressure_pa(self) -> float:
        """Absolute chamber-1 pressure at which the applied force is zero."""
        return self.patm + (self.f_chamber2 - self.f_gravity) / self.A1

    def substep_constants(self, dt: float) -> tuple[float, float, float, float]:
        """What one sub-step of length `dt` needs beyond the fields: (g_open, g_close, dt_m, damp).

        ``g = 1 − exp(−dt/τ)`` is the exact first-order lag of a valve over a
        held command, ``dt_m = dt/m``, ``damp = 1/(1 + dt_m σ)`` the implicit
        viscous friction. One definition for :meth:`advance` and the batched
        twin (:mod:`pneusid.rig.batch`); cached for the last `dt` (a rig in
        averaged mode always asks for the same one).
        """
        if dt != self._dt_cached:
            dt_m = dt / self.m
            self._constants = (1.0 - math.exp(-dt / self.tau_open), 1.0 - math.exp(-dt / self.tau_close),
                               dt_m, 1.0 / (1.0 + dt_m * self.sigma))
            self._dt_cached = dt
        return self._constants

    def advance(
        self,
        state: tuple[float, float, float, float, float],
        c1: float,
        c2: float,
        duration_s: float,
        n: int,
    ) -> tuple[float, float, float, float, float]:
        """Integrate `n` equal sub-steps over `duration_s` with commands c1, c2.

        ``state`` is (x_m, v_m_s, p_pa, a1, a2); v == 0.0 exactly is the
        stiction state. Returns the new state.
        """
        x, v, p, a1, a2 = state
        dt = duration_s / n
        g_open, g_close, dt_m, damp = self.substep_constants(dt)
        A1 = self.A1
        V0 = self.V0
        L = self.L
        f_const = self.f_gravity - self.f_chamber2
        patm = self.patm
        ps = self.ps
        RT = self.RT
        a_in = self.a_in
        a_out = self.a_out
        a_vol = self.a_vol
        k1, b1, phi1 = self.k1, self.b1, self.phi1
        k2, b2, phi2 = self.k2, self.b2, self.phi2
        r_lam = self.r_lam
        Fc, dF, vs, Fs = self.Fc, self.Fs - self.Fc, self.vs, self.Fs
        k_leak = self.k_leak
        exp = math.exp
        sqrt = math.sqrt
        copysign = math.copysign
        for _ in range(n):
            if a1 != c1:
                a1 += (c1 - a1) * (g_open if c1 > a1 else g_close)
                if -_SETTLED < a1 - c1 < _SETTLED:
                    a1 = c1
            if a2 != c2:
                a2 += (c2 - a2) * (g_open if c2 > a2 else g_close)
                if -_SETTLED < a2 - c2 < _SETTLED:
                    a2 = c2

            # --- mechanics (eq. 17 force, Stribeck friction, stiction) ---
            f = (p - patm) * A1 + f_const
            if v == 0.0:
                if abs(f) > Fs and not ((x <= 0.0 and f < 0.0) or (x >= L and f > 0.0)):
                    v = dt_m * (f - copysign(Fs, f)) * damp  # breakaway
            else:
                s = v / vs
                # exp(-s^2) < 1e-15 beyond |s| = 6: the Stribeck hump is gone.
                level = Fc + dF * exp(-s * s) if -6.0 < s < 6.0 else Fc
                vn = (v + dt_m * (f - copysign(level, v))) * damp
                v = 0.0 if vn * v <= 0.0 else vn  # crossing zero: stick (Karnopp)
            x += dt * v
            if x <= 0.0:
                x = 0.0
                if v < 0.0:
                    v = 0.0
            elif x >= L:
                x = L
                if v > 0.0:
                    v = 0.0

            # --- chamber 1 (Richer & Hurmuzlu eq. 12, ISO 6358 valves) ---
            # The forward flows are _flow() written out: these sub-steps are where
            # the rig spends its time (benchmarks/bench_rig.py), and inlining saves
            # a Python call per valve per sub-step.
            mdot = -a_out * k_leak * (p - patm)
            if p < ps:
                if a1 > _CLOSED:
                    r = p / ps
                    if r <= b1:
                        q = k1 * ps
                    elif r <= r_lam:
                        sq = (r - b1) / (1.0 - b1)
                        q = k1 * ps * sqrt(1.0 - sq * sq)
                    else:
                        q = k1 * ps * phi1 * (1.0 - r) / (1.0 - r_lam)
                    mdot += a_in * a1 * q
            elif p > ps:
                # Reversed pressure lifts the poppet: back flow to the supply.
                mdot += a_out * _flow(ps, p, k1, b1, r_lam, phi1)
            if p > patm:
                if a2 > _CLOSED:
                    r = patm / p
                    if r <= b2:
                        q = k2 * p
                    elif r <= r_lam:
                        sq = (r - b2) / (1.0 - b2)
                        q = k2 * p * sqrt(1.0 - sq * sq)
                    else:
                        q = k2 * p * phi2 * (1.0 - r) / (1.0 - r_lam)
                    mdot -= a_out * a2 * q
            elif p < patm:
                mdot += a_in * _flow(patm, p, k2, b2, r_lam, phi2)
            vol = V0 + A1 * x
            p += dt * (RT * mdot - a_vol * p * A1 * v) / vol
        return x, v, p, a1, a2
