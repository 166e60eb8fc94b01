"""The registry of every known configuration key: section -> key -> Field.

A scene is *physics* (``scene``, ``gas``, ``domain``, ``left``, ``right``, ``sensors``, ``cloud``,
``coupling``, ``burn``, ``wave``, ``run``) plus *numerics* (``numerics``). Unknown sections or keys,
wrong types and out-of-range values are rejected when a config is loaded (:mod:`.load`).

The burn parameters' names, defaults and units are those of :class:`diffsph.burn.rates.BurnParams`
(the one list of them).

``Field.note`` says, for each modelling choice of the paper's table in docs/physics.md (§10), what the
paper says and why the default is what it is (``diffsph show`` prints it beside the key).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from ..burn.rates import MASS_EXCHANGE, OH_TEMPERATURES, PARAM_UNITS, BurnParams
from ..core.gas.gsph import LIMITERS
from ..core.gas.scheme import PREDICTORS
from ..physics.thermo import THERMO_LAWS

_BURN_DOC = {"K": "K&V burn constant", "c2": "O&H pre-factor", "Ea2": "O&H activation energy",
             "T_ign": "ignition temperature", "Ea1": "kinetic activation energy",
             "Z_hyb": "kinetic pre-exponential factor"}


@dataclass(frozen=True)
class Field:
    """One key: its ``kind`` (:func:`diffsph.base.values.coerce`), ``default``, ``doc`` (meaning and
    unit in brackets; ``diffsph show`` writes it as the key's TOML comment), ``check``, ``choices``
    and ``note`` (what the paper says about the key and why the default; shown after the doc)."""

    kind: str  # float | int | bool | str | floats | strs | zones
    default: Any
    doc: str
    check: Callable[[Any], str | None] | None = None  # returns an error text or None
    choices: tuple | None = None
    note: str = ""  # the modelling choice behind the default: what the paper says and why (docs/physics.md §10)


def pos(v):
    return None if v > 0 else "must be > 0"


def nonneg(v):
    return None if v >= 0 else "must be >= 0"


def gt1(v):
    return None if v > 1 else "must be > 1"


def frac(v):
    return None if 0 <= v < 1 else "must be in [0, 1)"


def state_fields(side):
    return {
        "rho": Field("float", 1.0, f"{side} gas density [kg/m^3]", pos),
        "u": Field("float", 0.0, f"{side} gas velocity [m/s]"),
        "p": Field("float", 1.0, f"{side} gas pressure [Pa]", pos),
    }


SCHEMA: dict[str, dict[str, Field]] = {
    "scene": {
        "name": Field("str", "custom", "scene name"),
        "kind": Field("str", "riemann", "scene family", choices=("riemann", "tube", "dustywave", "dustyshock")),
        "description": Field("str", "", "free text"),
    },
    "gas": {
        "gamma": Field("float", 1.4, "ratio of specific heats", gt1),
        "R": Field("float", 287.05, "specific gas constant [J/(kg K)] (air)", pos),
    },
    "domain": {
        "x_min": Field("float", 0.0, "left end [m]"),
        "x_max": Field("float", 1.0, "right end [m]"),
        "x_membrane": Field("float", 0.5, "initial discontinuity / membrane [m]"),
        "left": Field("str", "wall", "left boundary", choices=("wall", "periodic")),
        "right": Field("str", "wall", "right boundary", choices=("wall", "periodic")),
    },
    "left": state_fields("left (driver)"),
    "right": state_fields("right (driven)"),
    "sensors": {
        "names": Field("strs", [], "sensor labels"),
        "positions": Field("floats", [], "sensor positions [m]"),
    },
    "cloud": {
        "enabled": Field("bool", False, "a particle cloud is present"),
        "x0": Field("float", 5.69, "cloud start [m]",
                    note="paper: an 80 mm cloud 10-90 mm from the end wall (its placement is ambiguous); diffsph: "
                         "5.69-5.77 m"),
        "x1": Field("float", 5.77, "cloud end [m]"),
        "theta_d": Field("float", 0.001, "initial particle volume fraction", frac),
        "diameter": Field("float", 40e-6, "particle diameter [m]", pos),
        "rho_material": Field("float", 2700.0, "particle material density [kg/m^3] (aluminium)", pos),
        "thermo": Field("str", "aluminium", "particle e(T) law: 'aluminium' (NIST-JANAF c_p(T), solid and liquid, "
                        "latent heat of melting at 933.47 K) or 'constant' (cloud.c_d)", choices=THERMO_LAWS,
                        note="paper: silent (no heat capacity given); diffsph: aluminium's tabulated c_p(T) and "
                             "melting, physics (c_p rises 900 -> 1200 J/(kg K) over 300-900 K; the particles reach "
                             "933 K)"),
        "c_d": Field("float", 900.0, "particle specific heat for thermo = 'constant' [J/(kg K)]", pos,
                     note="paper: silent; used only with cloud.thermo = 'constant' (aluminium at 300 K: 899)"),
        "melt_width": Field("float", 2.0, "thermo = 'aluminium': width of the melting plateau [K] (regularises "
                            "isothermal melting; 0 < width < 100)",
                            lambda v: None if 0 < v < 100 else "must be in (0, 100)",
                            note="paper: silent; pure Al melts isothermally, the width only makes T(e) "
                                 "differentiable"),
        "T0": Field("float", 0.0, "initial particle temperature [K]; 0 = the local gas temperature", nonneg,
                    note="paper: particles 'at rest under ambient conditions'; diffsph: the local gas temperature"),
        "u0": Field("float", 0.0, "initial particle velocity [m/s]"),
    },
    "coupling": {
        "drag": Field("str", "ingebo", "drag law (physics.drag registry) or 'off'",
                      note="paper: Ingebo [37]; diffsph: 27 Re^-0.84 as published with a Stokes floor below Re = 0.48, "
                           "no cap (10x below standard-sphere drag at Re ~ 3000)"),
        "drag_constant": Field("float", 0.0, "constant drag coefficient K [kg/(m^3 s)] for drag='constant'", nonneg),
        "heat": Field("str", "knudsen_katz", "Nusselt law (physics.heat registry) or 'off'",
                      note="paper: 'Knudsen Nusselt number' [38], no formula; diffsph: Nu = 2 + 0.459 Re^0.55 Pr^0.33"),
        "viscosity": Field("str", "hard_sphere", "gas viscosity law (physics.transport registry): 'hard_sphere' "
                           "(Chapman & Cowling's rigid-sphere first approximation, mu ~ sqrt(T)), 'chapman_enskog' "
                           "(Lennard-Jones collision integral), 'sutherland', 'constant'",
                           note="paper: 'Chapman and Cowling dynamic viscosity' [39]; diffsph: its rigid-sphere closed "
                                "form (17 % below air at 900 K; 'chapman_enskog' fits air to 1.5 %)"),
        "prandtl": Field("float", 0.72, "gas Prandtl number (coupling.conductivity = 'prandtl')", pos),
        "conductivity": Field("str", "eucken", "gas conductivity from the viscosity: 'eucken' (k = mu (c_p + 5R/4), "
                              "Pr = 0.737) or 'prandtl' (k = c_p mu / coupling.prandtl)", choices=("eucken", "prandtl"),
                              note="paper: silent; diffsph: Eucken's relation, the conductivity of the same kinetic "
                                   "theory as the viscosity (with the rigid-sphere mu, 28 % below air at 900 K)"),
        "radiation": Field("bool", True, "radiative exchange, eqs. (2)-(3)",
                           note="paper: eqs. (2)-(3), whose units lack the surface per volume; diffsph: 6 theta_d/d "
                                "eps sigma (T_g^4 - T_d^4)"),
        "emissivity": Field("float", 0.9, "particle emissivity", pos, note="paper: 0.9 [8]"),
        "collision": Field("bool", False, "particle-particle collision term, eq. (8)",
                           note="paper: eq. (8) on, no pressure law; diffsph: off (Harris-Crighton gives ~2e-8 Pa "
                                "and its stiff core ends exp6_inert when parcels pair at the wall; docs/physics.md §5)"),
        "collision_law": Field("str", "harris_crighton", "particle-pressure law of eq. (8) (physics.collision registry)",
                               note="paper: silent; 'slip' makes the paper's collision ~ drag statement hold"),
        "collision_ps": Field("float", 10.0, "collision pressure scale P_s [Pa] (harris_crighton)", nonneg),
        "collision_a": Field("float", 10.0, "collision sound speed a_c [m/s] ('ideal' law)", nonneg),
        "collision_slip": Field("float", 1.0, "C_s of the 'slip' law, P = C_s rho^_d |v_g - v_d|^2 [-]", nonneg),
        "drag_heating": Field("str", "gas", "where drag dissipation goes", choices=("gas", "split"),
                              note="paper: silent; diffsph: to the gas (the dissipation happens in its boundary layer)"),
        "packing": Field("bool", False, "hard-contact packing constraint for dense clouds (physics.packing): "
                         "inelastic parcel collisions at the packing fraction, the lost kinetic energy heats the parcels"),
        "packing_fraction": Field("float", 0.55, "packing fraction theta_p at which parcels touch (< theta_cp = 0.6 "
                                  "of the Harris-Crighton law)", frac),
    },
    "burn": {
        "model": Field("str", "none", "burn model", choices=("none", "kv", "oh", "kin", "tot")),
        "preset": Field("str", "", "Table 3 preset (test3..test7) or '' for the values below"),
        **{name: Field("float", float(getattr(BurnParams(), name)), f"{_BURN_DOC[name]} [{PARAM_UNITS[name]}]", pos)
           for name in BurnParams._fields},
        "phi": Field("float", 1.0, "oxidiser volume fraction in eq. (13)", pos, note="paper: sum phi = 1"),
        "ignition": Field("str", "smooth", "ignition switch", choices=("sharp", "smooth"),
                          note="paper: sharp, T > T_ign (eq. 9); diffsph: a logistic of burn.width, differentiable "
                               "in T_ign"),
        "width": Field("float", 5.0, "smooth switch width [K]", pos),
        "latch": Field("bool", True, "ignition latches once reached",
                       note="paper: silent; diffsph: latched (a burning particle does not go out when the gas cools)"),
        "theta_factor": Field("str", "one", "reading of theta_j in eq. (9)", choices=("one", "volume_fraction"),
                              note="paper: eq. (9) prints 3 theta_j rho^_j / tau_b; diffsph: theta_j = 1 (the literal "
                                   "1e-3 makes the O&H burn time ~240 ms, not the paper's few ms)"),
        "kv_diameter": Field("str", "current", "diameter in eq. (13)", choices=("current", "initial"),
                             note="paper: d in eq. (13), unspecified; diffsph: the current diameter (d^2-law)"),
        "oh_temperature": Field("str", "T5", "temperature in eq. (14): 'T5' (the scene's ideal reflected-shock "
                                "T_5, exact.shocktube), 'fixed' (burn.oh_T_fixed) or 'gas_local' (the gas at the parcel)",
                                choices=OH_TEMPERATURES,
                                note="paper: eq. (14) prints T_5; diffsph: T_5 of the ideal shock-tube relations "
                                     "of the scene's Table 2 states"),
        "oh_T_fixed": Field("float", 937.0, "temperature for oh_temperature='fixed' [K]", pos),
        "mass_exchange": Field("str", "merge", "particle side of the mass exchange: 'merge' (the burnt mass leaves "
                               "with the parcel's specific energy and velocity; conservative) or 'printed' (eqs. 5 "
                               "and 7 as printed; not energy-conserving)", choices=MASS_EXCHANGE,
                               note="paper: eqs. (5), (7) relax the burning particle's e and v towards the gas's; "
                                    "diffsph: the conservative merge (the printed form loses energy; measured in "
                                    "docs/physics.md §10)"),
        "heat_release": Field("float", 0.0, "heat of combustion released to the gas [J/kg]", nonneg,
                              note="paper: no heat-release term in its equations; diffsph: 0"),
        "t_ign_observed": Field("float", 0.0, "observed ignition time after the shock's reflection at the end wall [s] "
                                "(0 = none); inert runs then report max_Td at that time (summary ignition_estimate)",
                                nonneg),
        "time_reference": Field("str", "reflection", "t = 0 of the burn observables and the intensity export: "
                                "the incident shock's reflection at the end wall (S8) or membrane rupture (the fit config's "
                                "time_reference takes the same two words)",
                                choices=("reflection", "rupture")),
    },
    "wave": {
        "amplitude": Field("float", 1e-4, "relative density amplitude", pos),
        "wavelength": Field("float", 1.0, "wavelength [m]", pos),
        "eps": Field("float", 1.0, "dust-to-gas mass ratio", nonneg),
        "mach": Field("float", 2.0, "dustyshock upstream Mach number", pos),
    },
    "run": {
        "t_end": Field("float", 0.2, "end time [s]", pos),
        "n_snapshots": Field("int", 10, "field snapshots (evenly spaced, last at t_end)", pos),
        "records_per_snapshot": Field("int", 20, "sensor/diagnostic records between snapshots", pos),
        "parcel_records": Field("bool", False, "two-phase runs: also record every parcel's position, temperature and "
                                "burn rate at every record time (records parcel_x, parcel_T, parcel_rate; the synthetic "
                                "camera `diffsph render` reads them)"),
        "l1_window": Field("floats", [], "riemann scenes: [x0, x1] over which the density L1 error is taken ([] = domain); "
                                          "dustyshock: the window of its velocity L1 / relaxed state ([] = automatic)"),
    },
    "numerics": {
        "dtype": Field("str", "float64", "floating point precision", choices=("float64", "float32")),
        "particles": Field("int", 0, "riemann scenes: total gas particles (0 = use dx)", nonneg),
        "dx": Field("float", 0.0, "base particle spacing [m] (0 = from particles)", nonneg),
        "spacing": Field("str", "equal_mass", "riemann scenes: particle placement", choices=("equal_mass", "equal_spacing")),
        "refine": Field("zones", [], "refinement zones: [[x0, x1, factor], ...], factor a power of two"),
        "scheme": Field("str", "gsph", "gas shock capturing: Riemann-solver SPH or artificial viscosity",
                        choices=("gsph", "av")),
        "second_order": Field("bool", True, "gsph: MUSCL reconstruction of the pair states (limiter: numerics.limiter)"),
        "limiter": Field("str", "vanleer", "gsph: MUSCL slope limiter of the pair states (core.gas.gsph.LIMITERS)",
                         choices=tuple(LIMITERS)),
        "predictor": Field("str", "lagged", "gsph: how the step's mid-point pair states are predicted: 'lagged' (the "
                           "state moved dt/2 with the previous step's rates) or 'hancock' (the reconstructed face "
                           "states moved dt/2 along the Lagrangian equations with their own slopes, MUSCL-Hancock; "
                           "stable to a measured Courant number past 1 where 'lagged' stops near 0.5; a particle "
                           "phase still couples at the lagged mid-point state: docs/design.md)",
                           choices=PREDICTORS),
        "kernel": Field("str", "cubic", "SPH kernel", choices=("cubic", "quintic")),
        "eta": Field("float", 1.2, "h = eta * local particle spacing", pos),
        "stencil": Field("int", 0, "neighbours per side K (0 = automatic from kernel support)", nonneg),
        "dt_mode": Field("str", "fixed", "time step: 'adaptive' (from the flow every step: the measured Courant "
                         "number held at cfl) or 'fixed' (one step for the whole run from an a-priori signal-speed "
                         "bound: the reference, and the path for reverse-mode derivatives)", choices=("adaptive", "fixed"),
                         note="the paper does not state its time-step rule; fixed (the default) is one step from the "
                              "exact-solution states with a 1.5 margin; adaptive holds every step's measured Courant "
                              "number in [0.8, 1] x cfl (docs/design.md, benchmarks/adaptive_dt.py) with cfl = 0.5 and "
                              "cfl_limit = 0.75, but is not the default: tried as the default, reverse-mode gradients "
                              "through whole runs need the fixed step, and the dusty waves lose 21 % of their gas "
                              "amplitude at 0.5, the lagged predictor's stability edge (-0.33 % at 0.45; docs/design.md, "
                              "'The time step')"),
        "cfl": Field("float", 0.3, "Courant number: fixed: of the a-priori bound (the tube scenes set 0.2: the reflected "
                     "shock meeting the contact makes states the bound misses); adaptive: no step is accepted above "
                     "it (steps aim at dt_aim x cfl; the gas verification tests hold at 0.5)", pos),
        "dt_aim": Field("float", 0.95, "adaptive: the step aims at dt_aim x cfl from the last step's signal rate, so that "
                        "the rate's growth over one step rarely forces a redo", lambda v: None if 0 < v <= 1 else "must be in (0, 1]"),
        "cfl_low": Field("float", 0.8, "adaptive: a step whose measured Courant number falls below cfl_low x cfl (the "
                         "signal rate dropped within the step) is redone with the step from its own rate, so that the "
                         "measured number stays in [cfl_low, 1] x cfl (0 = no redo from below)",
                         lambda v: None if 0 <= v < 1 else "must be in [0, 1)"),
        "dt_max": Field("float", 0.0, "adaptive: the largest step [s] (0 = the record interval)", nonneg),
        "cfl_limit": Field("float", 0.5, "run is flagged if the measured Courant number exceeds this (the adaptive step "
                           "keeps it at or below cfl: set cfl_limit above cfl, e.g. 0.75 with cfl 0.5)", pos),
        "vmax": Field("float", 0.0, "signal speed bound for a fixed step [m/s] (0 = estimate); a bound given here makes "
                      "the step fixed (dt_mode = 'fixed')", nonneg),
        "alpha": Field("float", 1.0, "artificial viscosity alpha", nonneg),
        "beta": Field("float", 2.0, "signal-velocity beta", nonneg),
        "alpha_u": Field("float", 1.0, "artificial conduction alpha_u", nonneg),
        "av_switch": Field("bool", True, "compression switch on the viscosity (alpha only where div v < 0)"),
        "cloud_particles": Field("int", 80, "SPH particles in the cloud", pos),
        "cloud_eta": Field("float", 1.2, "cloud particles: h = cloud_eta * local cloud spacing", pos),
        "cloud_stencil": Field("int", 6, "cloud-cloud neighbours per side (collision term, cloud density); neighbours "
                               "beyond the kernel support add exactly zero, so a wider stencil only costs time", pos),
        "window": Field("int", 0, "gas particles in each cloud particle's window (0 = automatic)", nonneg),
        "cloud_order": Field("str", "index", "cloud density and smoothing lengths at the step's mid-point: in index "
                             "order (the end-of-step order; parcels crossing in the first half step are out of "
                             "order, a discrete event in the burn parameters) or from the sorted mid-point "
                             "positions (continuous when parcels cross; docs/fitting.md, roughness)",
                             choices=("sorted", "index")),
        "cloud_density": Field("str", "parcels", "the cloud's bulk density at a parcel (the dust-to-gas ratio of the "
                               "two-body relaxation, theta_d of the burn rates): parcels (cloud-cloud kernel, smoothing "
                               "length from the gaps to the nearest parcels) | gas (the gas-side volume fraction "
                               "interpolated with the parcel's window weights: on the gas's resolution)",
                               choices=("parcels", "gas")),
        "checkpoint": Field("str", "step", "reverse-mode rematerialisation", choices=("none", "step")),
    },
}
