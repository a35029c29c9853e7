r"""The full nonlinear EMB corner model: the paper's eqs (1)-(16) plus the DC motor.

Paper: Kim et al., "A Design of Intelligent Actuator Logic using Fuzzy Control for
EMB System" (shared/reference/paper-emb-fuzzy-control.txt). Drivetrain: DC motor ->
sun gear -> single-stage planetary (3 lumped planets, ring fixed to the housing) ->
nut carrier -> roller screw -> spindle/inner pad; floating caliper (outer pad).

State vector ``x`` (13 float64 entries, index constants ``I_*`` below)::

    0  i      motor current                                  A
    1  th_s   sun gear / rotor angle (absolute)              rad
    2  w_s    sun speed                                      rad/s
    3  th_p   planet spin, relative to the carrier (eq 4)    rad
    4  w_p    its rate                                       rad/s
    5  th_c   planet revolution = carrier pin angle          rad
    6  w_c    its rate                                       rad/s
    7  th_n   nut carrier angle                              rad
    8  w_n    its rate                                       rad/s
    9  z_s    spindle position, + toward the disc            m
    10 v_s    spindle speed                                  m/s
    11 z_b    caliper housing position, + toward the disc    m
    12 v_b    caliper speed                                  m/s

All zero is the released state at rest with every clearance centred. Input: the
motor terminal voltage ``V`` (volt), held over a step.

Motor:  L di/dt = V - R i - K_e w_s,  T_m = K_t i.

Interpretations where the paper is ambiguous or inconsistent (and why)
-----------------------------------------------------------------------
1. Backlash conditions (eqs 2-3, 5-6, 8-9, 11-12). The stiffness functions f_*1 are
   dead zones on the *position* deflection with clearance B on each side (0 for
   |d| < B, d -+ B outside), exactly as eqs 2, 5, 8, 11 write them. The damping
   functions f_*2 (eqs 3, 6, 9, 12) compare a *velocity* with the length B, which is
   dimensionally meaningless; we use the same position condition as the stiffness
   term: f_*2 = d' (the deflection rate) while the element is in contact
   (|d| >= B) and 0 inside the clearance. Contact damping acts only in contact.
   B is the per-side clearance; the total free play is 2 B.
2. Friction load. The paper's load-dependent friction multiplies the transmitted
   *torque* in eqs 1 and 4 (M_sg1 (r_s k_sp |f_sp1| + r_s c_sp |f_sp2|)), so M_sg1 and
   M_pg1 are dimensionless, and the transmitted *axial force* in eq 10
   (M_n1 (K_ns |f_ns1| + C_ns |f_ns2|)), so M_n1 is in N m/N. We keep both as written.
   Eq 1's bracket is garbled in the text (it repeats |f_sp1| and loses the mesh
   reaction); we read it as friction M_s0 + M_sg1 r_s(k_sp|f_sp1| + c_sp|f_sp2|) plus
   the mesh reaction r_s(k_sp f_sp1 + c_sp f_sp2), which is what eqs 4 and 7 need
   for action = reaction.
3. Eq 4 writes J_p (th_p'' - th_s''); eq 7 has the inertia coupling -J_p th_p''. The
   kinetic energy that yields eq 7 is J_p (th_c' - th_p')^2/2 + m_p r_n^2 th_c'^2/2,
   whose Lagrange equation for th_p is J_p (th_p'' - th_c''): we read th_s'' in eq 4
   as a typo for th_c'' and solve the coupled 2x2 mass matrix exactly. This also
   makes eq 2's kinematics consistent (rolling: r_s w_s = r_s w_c + r_p w_p,
   r_p w_p = (r_n + r_p) w_c, ratio N = 1 + (r_n + r_p)/r_s).
4. Planet bearing friction (C_p w_p, M_p0, M_pg1) acts on th_p (eq 4) with its
   reaction on th_c (eq 7), as the paper writes; while the planets roll, w_p and
   w_p - w_c have the same sign, so the pair dissipates.
5. Sign of the caliper reaction (eq 16). The nut rides in the housing, so the screw
   deflection is d_ns = (p/2pi) th_n + z_b - z_s (eq 11): the thrust that pushes the
   spindle forward (eq 13: -K_ns f_ns1) pushes the housing backward (eq 16:
   +K_ns f_ns1). The housing moves to z_b < 0 and compresses the outer pad / caliper
   spring K_c z_b (linear, both signs, as eq 16 writes it).
6. F_bt in eq 16 is "caliper frictional force coming from the sliding pin": a
   Coulomb friction of magnitude F_bt opposing the caliper's motion, not a constant
   push.
7. Spindle gap functions (eqs 14-15). The disc is fixed; the inner pad touches it
   when z_s >= BG (z_s absolute, as written). ff_sp1 = z_s - BG; eq 15's ff_sp2 = z_s
   multiplies the damping C_sp1, so it must be the *rate* z_s'. A pad can only push:
   the pad force F_pad = max(0, K_sp1 ff_sp1 + C_sp1 ff_sp2), which is also the
   clamp force the corner reports. It is exactly 0 while z_s < BG.
8. sgn() friction (eqs 1, 4, 10, 16) is a Karnopp stick-slip model, not a smooth
   tanh: a tanh creeps under any torque below breakaway and adds a stiff pole.
   Per friction element with speed v, limit F_lim (static = kinetic, the paper has
   one coefficient set) and band v_band (parameters [stick]):

   * |v| > v_band (slip): friction = F_lim sgn(v);
   * |v| <= v_band (stick): the friction that gives the element the acceleration
     -v/tau (tau = stick_relaxation_s), i.e. holds it and bleeds off the residual
     speed; if that exceeds F_lim the element breaks away with F_lim.

   From rest (v = 0 exactly) a torque below breakaway leaves the element exactly at
   rest. The bands are sized so that friction alone cannot carry a speed across a
   band within one integration step (comments in emb_default.toml).
9. C_sn (rotor-nut relative viscous coupling, eqs 1 and 10) is kept; its default is 0.

The right-hand side is compiled with numba (``cache=True``); ``rhs`` writes dx/dt
into ``out`` so that the integrator allocates nothing per step.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from plant import params as P

# Derived constants appended after the PlantParams fields by ``pack_params`` (so the
# compiled RHS multiplies by reciprocals instead of dividing).
D_LEAD = P.N_PARAMS + 0        # p / 2pi, m/rad
D_R_RING = P.N_PARAMS + 1      # r_n + r_p, m
D_INV_TAU = P.N_PARAMS + 2     # 1 / stick_relaxation_s
D_INV_L = P.N_PARAMS + 3
D_INV_J_S = P.N_PARAMS + 4
D_INV_J_P = P.N_PARAMS + 5
D_INV_M_R2 = P.N_PARAMS + 6    # 1 / (m_p r_n^2)
D_INV_J_N = P.N_PARAMS + 7
D_INV_M_SP = P.N_PARAMS + 8
D_INV_M_B = P.N_PARAMS + 9
D_M_R2 = P.N_PARAMS + 10       # m_p r_n^2
N_PACKED = P.N_PARAMS + 11

N_STATES = 13
(I_I, I_TH_S, I_W_S, I_TH_P, I_W_P, I_TH_C, I_W_C, I_TH_N, I_W_N,
 I_Z_S, I_V_S, I_Z_B, I_V_B) = range(N_STATES)
STATE_NAMES = ("i_a", "th_s_rad", "w_s_rad_s", "th_p_rad", "w_p_rad_s", "th_c_rad",
               "w_c_rad_s", "th_n_rad", "w_n_rad_s", "z_s_m", "v_s_m_s", "z_b_m", "v_b_m_s")


def pack_params(params: P.PlantParams) -> np.ndarray:
    """The float64 vector the compiled model reads: the fields, then derived constants."""
    derived = np.empty(N_PACKED - P.N_PARAMS)
    derived[D_LEAD - P.N_PARAMS] = params.lead_m_per_rad
    derived[D_R_RING - P.N_PARAMS] = params.carrier_radius_m + params.planet_radius_m
    derived[D_INV_TAU - P.N_PARAMS] = 1.0 / params.stick_relaxation_s
    derived[D_INV_L - P.N_PARAMS] = 1.0 / params.inductance_h
    derived[D_INV_J_S - P.N_PARAMS] = 1.0 / params.sun_inertia_kg_m2
    derived[D_INV_J_P - P.N_PARAMS] = 1.0 / params.planet_inertia_kg_m2
    m_r2 = params.planet_mass_kg * params.carrier_radius_m ** 2
    derived[D_INV_M_R2 - P.N_PARAMS] = 1.0 / m_r2
    derived[D_INV_J_N - P.N_PARAMS] = 1.0 / params.nut_inertia_kg_m2
    derived[D_INV_M_SP - P.N_PARAMS] = 1.0 / params.spindle_mass_kg
    derived[D_INV_M_B - P.N_PARAMS] = 1.0 / params.caliper_mass_kg
    derived[D_M_R2 - P.N_PARAMS] = m_r2
    return np.concatenate([params.as_array(), derived])


@nb.njit(cache=True, inline="always", error_model="numpy")
def _dead_zone(d: float, b: float) -> float:
    """f_*1 of eqs 2, 5, 8, 11: 0 for |d| < b, d - b for d >= b, d + b for d <= -b."""
    if d >= b:
        return d - b
    if d <= -b:
        return d + b
    return 0.0


@nb.njit(cache=True, inline="always", error_model="numpy")
def _contact_rate(d: float, d_rate: float, b: float) -> float:
    """f_*2 of eqs 3, 6, 9, 12: the deflection rate while in contact (|d| >= b), else 0."""
    if d >= b or d <= -b:
        return d_rate
    return 0.0


@nb.njit(cache=True, inline="always", error_model="numpy")
def _karnopp(v: float, f_stick: float, limit: float, band: float) -> float:
    """Friction (subtracted from the element's generalised force), see docstring item 8.

    ``f_stick`` is the friction that would give the element the acceleration -v/tau.
    """
    if v > band:
        return limit
    if v < -band:
        return -limit
    if f_stick > limit:
        return limit
    if f_stick < -limit:
        return -limit
    return f_stick


@nb.njit(cache=True, inline="always", error_model="numpy")
def pad_force_n(z_s: float, v_s: float, p: np.ndarray) -> float:
    """Inner-pad (clamp) force of eqs 13-15, N: 0 in the gap, max(0, K x + C x') in contact."""
    gap = p[P.IDX_PAD_GAP_M]
    if z_s < gap:
        return 0.0
    f = p[P.IDX_PAD_N_PER_M] * (z_s - gap) + p[P.IDX_PAD_N_S_PER_M] * v_s  # eq 13 with 14, 15
    return f if f > 0.0 else 0.0


@nb.njit(cache=True, error_model="numpy", inline="always")
def rhs(x: np.ndarray, voltage_v: float, p: np.ndarray, out: np.ndarray) -> None:
    """dx/dt of the full model for terminal voltage ``voltage_v`` (V); writes ``out``."""
    i = x[0]
    th_s = x[1]
    w_s = x[2]
    th_p = x[3]
    w_p = x[4]
    th_c = x[5]
    w_c = x[6]
    th_n = x[7]
    w_n = x[8]
    z_s = x[9]
    v_s = x[10]
    z_b = x[11]
    v_b = x[12]

    r_s = p[P.IDX_SUN_RADIUS_M]
    r_p = p[P.IDX_PLANET_RADIUS_M]
    r_n = p[P.IDX_CARRIER_RADIUS_M]
    r_r = p[D_R_RING]        # ring pitch radius r_n + r_p (eq 5)
    lead = p[D_LEAD]         # p / 2pi, m/rad (eqs 10-12)
    inv_tau = p[D_INV_TAU]   # 1 / stick relaxation time

    # Motor: L di/dt = V - R i - K_e w_s; T_m = K_t i.
    di = (voltage_v - p[P.IDX_RESISTANCE_OHM] * i - p[P.IDX_BACK_EMF_V_S_PER_RAD] * w_s) \
        * p[D_INV_L]
    t_m = p[P.IDX_TORQUE_CONSTANT_NM_PER_A] * i

    # Sun-planet mesh, eqs 2-3.
    d_sp = r_s * th_s - r_s * th_c - r_p * th_p
    dd_sp = r_s * w_s - r_s * w_c - r_p * w_p
    f_sp1 = _dead_zone(d_sp, p[P.IDX_SUN_PLANET_BACKLASH_M])
    f_sp2 = _contact_rate(d_sp, dd_sp, p[P.IDX_SUN_PLANET_BACKLASH_M])
    k_sp = p[P.IDX_SUN_PLANET_MESH_N_PER_M]
    c_sp = p[P.IDX_SUN_PLANET_MESH_N_S_PER_M]
    f_mesh_sp = k_sp * f_sp1 + c_sp * f_sp2
    load_sp = r_s * (k_sp * abs(f_sp1) + c_sp * abs(f_sp2))   # eq 1 friction load (torque)

    # Planet-ring mesh, eqs 5-6.
    d_pr = r_p * th_p - r_r * th_c
    dd_pr = r_p * w_p - r_r * w_c
    f_pr1 = _dead_zone(d_pr, p[P.IDX_PLANET_RING_BACKLASH_M])
    f_pr2 = _contact_rate(d_pr, dd_pr, p[P.IDX_PLANET_RING_BACKLASH_M])
    k_pr = p[P.IDX_PLANET_RING_MESH_N_PER_M]
    c_pr = p[P.IDX_PLANET_RING_MESH_N_S_PER_M]
    f_mesh_pr = k_pr * f_pr1 + c_pr * f_pr2
    load_pr = r_p * (k_pr * abs(f_pr1) + c_pr * abs(f_pr2))   # eq 4 friction load (torque)

    # Planet pin - nut carrier bearing, eqs 8-9.
    d_pn = r_n * (th_c - th_n)
    dd_pn = r_n * (w_c - w_n)
    f_pn1 = _dead_zone(d_pn, p[P.IDX_PLANET_PIN_BACKLASH_M])
    f_pn2 = _contact_rate(d_pn, dd_pn, p[P.IDX_PLANET_PIN_BACKLASH_M])
    f_pin = p[P.IDX_PLANET_PIN_N_PER_M] * f_pn1 + p[P.IDX_PLANET_PIN_N_S_PER_M] * f_pn2

    # Nut - spindle (roller screw), eqs 11-12.
    d_ns = lead * th_n + z_b - z_s
    dd_ns = lead * w_n + v_b - v_s
    f_ns1 = _dead_zone(d_ns, p[P.IDX_NUT_SPINDLE_BACKLASH_M])
    f_ns2 = _contact_rate(d_ns, dd_ns, p[P.IDX_NUT_SPINDLE_BACKLASH_M])
    k_ns = p[P.IDX_NUT_SPINDLE_N_PER_M]
    c_ns = p[P.IDX_NUT_SPINDLE_N_S_PER_M]
    f_screw = k_ns * f_ns1 + c_ns * f_ns2
    load_ns = k_ns * abs(f_ns1) + c_ns * abs(f_ns2)           # eq 10 friction load (force)

    # Pad / disc gap, eqs 14-15.
    f_pad = pad_force_n(z_s, v_s, p)

    c_sn_term = p[P.IDX_SUN_NUT_VISCOUS_NM_S_PER_RAD] * (w_s - w_n)   # C_sn, eqs 1 and 10

    # Sun gear, eq 1: J_s w_s' = T_m - C_s w_s - C_sn(w_s - w_n) - r_s F_sp - friction.
    j_s = p[P.IDX_SUN_INERTIA_KG_M2]
    q_s = t_m - p[P.IDX_SUN_VISCOUS_NM_S_PER_RAD] * w_s - c_sn_term - r_s * f_mesh_sp
    fr_s = _karnopp(w_s, q_s + j_s * w_s * inv_tau,
                    p[P.IDX_SUN_STATIC_NM] + p[P.IDX_SUN_LOAD_COEFFICIENT] * load_sp,
                    p[P.IDX_SUN_BAND_RAD_S])
    dw_s = (q_s - fr_s) * p[D_INV_J_S]

    # Planet spin, eq 4, and revolution, eq 7 (coupled mass matrix, docstring item 3):
    #   J_p (w_p' - w_c')              = q_p - fr_p
    #   -J_p w_p' + (J_p + m_p r_n^2) w_c' = q_c + fr_p
    j_p = p[P.IDX_PLANET_INERTIA_KG_M2]
    m_r2 = p[D_M_R2]
    c_p_term = p[P.IDX_PLANET_VISCOUS_NM_S_PER_RAD] * w_p
    q_p = r_p * f_mesh_sp - r_p * f_mesh_pr - c_p_term                   # eq 4
    q_c = r_s * f_mesh_sp + r_r * f_mesh_pr - r_n * f_pin + c_p_term      # eq 7
    # w_p' = ((J_p + m r^2) q_p + J_p q_c - m r^2 fr_p) / (J_p m r^2); stick: w_p' = -w_p/tau
    fr_p_stick = ((j_p + m_r2) * q_p + j_p * q_c) * p[D_INV_M_R2] + j_p * w_p * inv_tau
    fr_p = _karnopp(w_p, fr_p_stick,
                    p[P.IDX_PLANET_STATIC_NM] + p[P.IDX_PLANET_LOAD_COEFFICIENT] * load_pr,
                    p[P.IDX_PLANET_BAND_RAD_S])
    dw_c = (q_p + q_c) * p[D_INV_M_R2]
    dw_p = dw_c + (q_p - fr_p) * p[D_INV_J_P]

    # Nut carrier, eq 10: J_n w_n' = r_n F_pn - (p/2pi) F_ns - C_n w_n - C_sn(w_n - w_s) - fr.
    j_n = p[P.IDX_NUT_INERTIA_KG_M2]
    q_n = r_n * f_pin - lead * f_screw - p[P.IDX_NUT_VISCOUS_NM_S_PER_RAD] * w_n + c_sn_term
    fr_n = _karnopp(w_n, q_n + j_n * w_n * inv_tau,
                    p[P.IDX_NUT_STATIC_NM] + p[P.IDX_NUT_LOAD_M] * load_ns,
                    p[P.IDX_NUT_BAND_RAD_S])
    dw_n = (q_n - fr_n) * p[D_INV_J_N]

    # Spindle, eq 13: m_sp z_s'' = F_ns - F_pad - C_sb (z_s' - z_b').
    c_sb_term = p[P.IDX_SPINDLE_CALIPER_N_S_PER_M] * (v_s - v_b)
    dv_s = (f_screw - f_pad - c_sb_term) * p[D_INV_M_SP]

    # Caliper, eq 16: m_b z_b'' = -F_ns - K_c z_b - C_c z_b' + C_sb (z_s' - z_b') - F_bt sgn.
    m_b = p[P.IDX_CALIPER_MASS_KG]
    q_b = -f_screw - p[P.IDX_CALIPER_N_PER_M] * z_b - p[P.IDX_CALIPER_N_S_PER_M] * v_b + c_sb_term
    fr_b = _karnopp(v_b, q_b + m_b * v_b * inv_tau, p[P.IDX_CALIPER_PIN_N],
                    p[P.IDX_CALIPER_BAND_M_S])
    dv_b = (q_b - fr_b) * p[D_INV_M_B]

    out[0] = di
    out[1] = w_s
    out[2] = dw_s
    out[3] = w_p
    out[4] = dw_p
    out[5] = w_c
    out[6] = dw_c
    out[7] = w_n
    out[8] = dw_n
    out[9] = v_s
    out[10] = dv_s
    out[11] = v_b
    out[12] = dv_b


@nb.njit(cache=True, error_model="numpy")
def clamp_force_n(x: np.ndarray, p: np.ndarray) -> float:
    """Clamp force of state ``x`` (N): the inner-pad force of eqs 13-15."""
    return pad_force_n(x[9], x[10], p)


def rest_state() -> np.ndarray:
    """The released state at rest, every clearance centred (all zeros)."""
    return np.zeros(N_STATES, dtype=np.float64)


# numba does not track cross-file dependencies of its cache: drop stale entries now,
# before anything compiled is loaded (see plant/_numba_cache.py).
from plant import _numba_cache  # noqa: E402

_numba_cache.ensure_fresh(rhs._cache._cache_path)
