"""The registry of every known configuration key: section -> key -> Field.

A scene is *physics* (``scene``, ``gas``, ``domain``, ``left``, ``right``, ``sensors``, ``cloud``,
``coupling``, ``burn``, ``wave``, ``run``) plus *numerics* (``numerics``). Unknown sections or keys,
wrong types and out-of-range values are rejected when a config is loaded (:mod:`.load`).

The burn parameters' names, defaults and units are those of :class:`diffsph.burn.rates.BurnParams`
(the one list of them).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from ..burn.rates import PARAM_UNITS, BurnParams

_BURN_DOC = {"K": "K&V burn constant", "c2": "O&H pre-factor", "Ea2": "O&H activation energy",
             "T_ign": "ignition temperature", "Ea1": "kinetic activation energy",
             "Z_hyb": "kinetic pre-exponential factor"}


@dataclass(frozen=True)
class Field:
    kind: str  # float | int | bool | str | floats | strs | zones
    default: Any
    doc: str
    check: Callable[[Any], str | None] | None = None  # returns an error text or None
    choices: tuple | None = None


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
        "x0": Field("float", 5.69, "cloud start [m]"),
        "x1": Field("float", 5.77, "cloud end [m]"),
        "theta_d": Field("float", 0.001, "initial particle volume fraction", frac),
        "diameter": Field("float", 40e-6, "particle diameter [m]", pos),
        "rho_material": Field("float", 2700.0, "particle material density [kg/m^3] (aluminium)", pos),
        "c_d": Field("float", 900.0, "particle specific heat [J/(kg K)] (aluminium)", pos),
        "T0": Field("float", 0.0, "initial particle temperature [K]; 0 = the local gas temperature", nonneg),
        "u0": Field("float", 0.0, "initial particle velocity [m/s]"),
    },
    "coupling": {
        "drag": Field("str", "ingebo", "drag law (physics.drag registry) or 'off'"),
        "drag_constant": Field("float", 0.0, "constant drag coefficient K [kg/(m^3 s)] for drag='constant'", nonneg),
        "heat": Field("str", "knudsen_katz", "Nusselt law (physics.heat registry) or 'off'"),
        "viscosity": Field("str", "chapman_enskog", "gas viscosity law (physics.transport registry; Chapman-Enskog = the paper's Chapman & Cowling)"),
        "prandtl": Field("float", 0.72, "gas Prandtl number", pos),
        "radiation": Field("bool", True, "radiative exchange, eqs. (2)-(3)"),
        "emissivity": Field("float", 0.9, "particle emissivity", pos),
        "collision": Field("bool", False, "particle-particle collision term, eq. (8)"),
        "collision_law": Field("str", "harris_crighton", "particle-pressure law of eq. (8) (physics.collision registry)"),
        "collision_ps": Field("float", 10.0, "collision pressure scale P_s [Pa] (harris_crighton)", nonneg),
        "collision_a": Field("float", 10.0, "collision sound speed a_c [m/s] ('ideal' law)", nonneg),
        "drag_heating": Field("str", "gas", "where drag dissipation goes", choices=("gas", "split")),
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
        "phi": Field("float", 1.0, "oxidiser volume fraction in eq. (13)", pos),
        "ignition": Field("str", "smooth", "ignition switch", choices=("sharp", "smooth")),
        "width": Field("float", 5.0, "smooth switch width [K]", pos),
        "latch": Field("bool", True, "ignition latches once reached"),
        "theta_factor": Field("str", "one", "reading of theta_j in eq. (9)", choices=("one", "volume_fraction")),
        "kv_diameter": Field("str", "current", "diameter in eq. (13)", choices=("current", "initial")),
        "oh_temperature": Field("str", "gas_local", "temperature in eq. (14)", choices=("gas_local", "fixed")),
        "oh_T_fixed": Field("float", 937.0, "temperature for oh_temperature='fixed' [K]", pos),
        "heat_release": Field("float", 0.0, "heat of combustion released to the gas [J/kg]", nonneg),
        "t_ign_observed": Field("float", 0.0, "observed ignition time after the shock's reflection at the end wall [s] "
                                "(0 = none); inert runs then report max_Td at that time (summary ignition_estimate)",
                                nonneg),
        "time_reference": Field("str", "reflection", "t = 0 of the burn observables and the intensity export: "
                                "the incident shock's reflection at the end wall (S8) or membrane rupture",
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
        "second_order": Field("bool", True, "gsph: MUSCL (van Leer) reconstruction of the pair states"),
        "kernel": Field("str", "cubic", "SPH kernel", choices=("cubic", "quintic")),
        "eta": Field("float", 1.2, "h = eta * local particle spacing", pos),
        "stencil": Field("int", 0, "neighbours per side K (0 = automatic from kernel support)", nonneg),
        "cfl": Field("float", 0.3, "Courant number of the fixed time step", pos),
        "cfl_limit": Field("float", 0.5, "run is flagged if the measured Courant number exceeds this", pos),
        "vmax": Field("float", 0.0, "signal speed bound used for dt [m/s] (0 = estimate)", nonneg),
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
