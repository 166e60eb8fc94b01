r"""Fit configuration files (TOML), validated against a registry of every known key.

Layout (every key but the experiments' ``name``/``scene``/``curve`` has a default)::

    [fit]
    mode = "frozen+coupled"      # frozen | coupled | frozen+coupled (frozen fit, then a coupled polish)
    burn_model = "oh"            # kv | oh | kin | tot  (scene burn.model: K&V, O&H, kinetic, total)
    window = [-0.5e-3, 4.0e-3]   # [s] on the data clock (time zero: see time_reference)
    time_reference = "reflection"   # reflection (incident shock at the end wall) | rupture (the membrane's,
                                 # t = 0 of the simulation; "membrane" is accepted as its old name)
    exposure = 40e-6             # [s] camera exposure the model curve is averaged over (0: none)
    fit_baseline = true          # fit a constant camera background besides the scale
    observable = "burn_rate"     # burn_rate | burn_rate_rad
    history_dt = 5e-6            # [s] record spacing of histories and model curves
    overrides = ["numerics.dx=8e-3"]   # scene overrides for every experiment (the fit's resolution)
    remat = "step"               # reverse-mode memory: none | step | two_level (coupled mode)
    step_schedule = "held"       # adaptive steps, coupled mode: held (replay the inert run's) | free
    cache = true                 # cache inert histories on disk (see diffsph.fit.history.cache_dir)

    [burn]                       # fixed burn settings and fixed parameter values (scene [burn] keys)
    preset = "test3"             # a Table 3 row; explicit K, c2, Ea2, T_ign, Ea1, Z_hyb override it
    ignition = "smooth"
    width = 5.0

    [params.c2]                  # one table per free parameter: K, c2, Ea2 (or E_a2), T_ign, Ea1, Z_hyb
    init = 1.39e-5               # start (one value, or one per experiment when shared = false)
    bounds = [1e-7, 1e-3]        # strictly around init
    scale = "log"                # linear | log (default: log for K, c2, Z_hyb)
    shared = true                # one value for all experiments (default: false for T_ign only)

    [optimizer]                  # the (first) stage
    method = "lm"                # lm | optx-lm | lbfgs | adam
    max_iter = 50
    tol = 1e-8
    gtol = 1e-10
    jac = "fwd"                  # fwd (jax.jacfwd) | jvp (one jax.jvp per parameter) | rev (jax.jacrev)
                                 # | fd (central differences, one batch; fd_step = 1e-3 relative) | fd_forward
    learning_rate = 0.05         # adam only
    lambda0 = 0.3                # lm only: initial damping, relative to the column scaling (a frozen first
                                 # stage; 1.0 for the polish and when mode = "coupled")
    speculate = true             # lm only: after an accepted step, evaluate the next trial with its
                                 # Jacobian (saves one residual run per accepted step; same iterates
                                 # up to round-off)
    broyden = false              # lm only: Broyden secant updates of the Jacobian between exact ones
                                 # (fewer Jacobians for many parameters; docs/fitting.md "Secant LM")
    stop = "statistical"         # lm only: converged when a further step could not matter statistically:
    stop_step = 0.1              #   the Gauss-Newton step below 0.1 standard errors in every parameter,
    stop_chi2 = 0.01             #   or the predicted chi^2 decrease below 0.01, confirmed with central
    stop_resolution = 0.3        #   differences at 0.3 standard errors (diffsph.fit.optimize.stopping);
                                 #   "relative": only the tol/gtol tests
    stop_axes = "principal"      #   those differences along the covariance's principal axes ("coordinate":
                                 #   each parameter alone)
    stop_line_chi2 = 1.0         #   where the linear model fails (predicted decrease <= 1 but not realised):
                                 #   the loss along the Gauss-Newton step ("chi2_realised")

    [polish]                     # the coupled stage of mode = "frozen+coupled"
    method = "lm"
    max_iter = 4
    tol = 1e-6
    gtol = 1e-8
    jac = "fwd"

    [start]                      # a global start before the first stage (diffsph.fit.start)
    method = "none"              # none | grid
    mode = ""                    # frozen | coupled ('' = the first stage's)
    points = 7                   # per free parameter, cell centres of its bounds (or axes = ["K=1e5:1e6:9:log", ...])
    starts = 1                   # run the first stage from this many of the grid's lowest basins, keep the best

    [model_error]                # the model's resolution error as noise (diffsph.fit.model_error)
    method = "none"              # none | resolution: before the final stage, sigma_m = k |I(dx) - I(dx_c)|
    dx = 0.0                     # dx_c [m] (0: half the fit's dx)
    order = 1.0                  # convergence order p of the curve in dx (k from Richardson: dx^p / |dx_c^p - dx^p|)
    spread = 1                   # running maximum over +-spread samples

    [uncertainty]
    kind = "fisher"              # fisher | sandwich
    profile = "auto"             # profile-likelihood intervals where Gauss-Newton's would be off by > 1.5x
                                 # (a screen: the loss at the ends of each GN interval); always | never
    inflate = "measured"         # widen the intervals by the twin-measured factor of this model and mode
                                 # (diffsph.fit.uncertainty.COVERAGE_INFLATION; coupled: not measured); none | factor

    [[experiment]]
    name = "exp6"
    scene = "exp6_inert"         # built-in scene or TOML file (relative to this file); needs a cloud
    curve = "data/exp6_synthetic.csv"   # CSV or HDF5 (file.h5[:/group]), relative to this file
    overrides = []               # scene overrides for this experiment only
    T_ign = 718.0                # optional: fixed T_ign, or the start of a per-experiment free T_ign
    time_reference = "reflection"  # optional, default fit.time_reference
    time_shift = 0.0             # [s] added to the file's times
    exposure = 40e-6             # optional, default fit.exposure

Every problem raises :class:`~diffsph.base.errors.ConfigError` naming the file and the key
(``exp6.toml: params.T_ign: init 900 lies outside bounds [650, 800]``), or the ``--set`` text when an
override caused it (``--set params.T_ign.init=900: ...``); the CLI turns it into exit code 2 before
anything is run or written.

Time references share the scene's vocabulary (``burn.time_reference``): ``reflection | rupture``.
``membrane`` (this file's spelling before) is read as ``rupture``.
"""
from __future__ import annotations

import copy
import dataclasses
import tomllib
from pathlib import Path
from typing import Any, Callable, Optional

from ..base.errors import ConfigError
from ..base.extras import require
from ..base.values import coerce
from ..burn.presets import PRESETS, preset
from ..burn.rates import BurnParams
from ..scenes.load import coerce_key
from ..scenes.schema import SCHEMA
from .experiment import ALIASES, PARAM_NAMES, ExperimentSpec, canonical_name
from .start import start_axes
from .transforms import ParamSpace, ParamSpec

__all__ = ["FIT_SCHEMA", "PARAM_KEYS", "EXPERIMENT_KEYS", "ParamDef", "FitConfig", "load_fit_config",
           "parse_fit_config", "MODES"]

MODES = ("frozen", "coupled", "frozen+coupled")
METHODS = ("lm", "optx-lm", "lbfgs", "adam")


@dataclasses.dataclass(frozen=True)
class Key:
    kind: str  # float | int | bool | str | floats | strs | float_or_floats
    default: Any
    doc: str
    check: Optional[Callable[[Any], Optional[str]]] = None
    choices: Optional[tuple] = None
    required: bool = False
    aliases: Optional[dict] = None  # old spelling -> name (base.values.coerce)


#: the time references: the scene's vocabulary (scenes.schema burn.time_reference); "membrane" was this
#: file's name for the rupture before the two were made one
TIME_REFERENCES = ("reflection", "rupture")
TIME_REFERENCE_ALIASES = {"membrane": "rupture"}


def _pos(v):
    return None if v > 0 else "must be > 0"


def _nonneg(v):
    return None if v >= 0 else "must be >= 0"


def _ge1(v):
    return None if v >= 1 else "must be >= 1 (a widening)"


def _pair(v):
    if len(v) != 2:
        return "must be [t0, t1]"
    return None if v[0] < v[1] else f"needs t0 < t1, got {v}"


def _opt_keys(max_iter, tol, gtol, lambda0):
    return {
        "method": Key("str", "lm", "optimiser", choices=METHODS),
        "max_iter": Key("int", max_iter, "iteration budget", _pos),
        "tol": Key("float", tol, "relative loss / step tolerance", _pos),
        "gtol": Key("float", gtol, "gradient (cosine) tolerance", _pos),
        "jac": Key("str", "fwd", "Jacobian of LM: fwd (jax.jacfwd), jvp (one jax.jvp per parameter), rev "
                   "(jax.jacrev), fd (central differences, 2p runs in one batch), fd_forward (forward "
                   "differences: p + 1 runs, the centre being the residual LM needs anyway; the stopping test "
                   "still confirms with central differences)",
                   choices=("fwd", "jvp", "rev", "fd", "fd_forward")),
        "fd_step": Key("float", 1e-3, "jac = fd / fd_forward: step relative to each parameter's value", _pos),
        "learning_rate": Key("float", 0.05, "adam learning rate", _pos),
        "lambda0": Key("float", lambda0, "LM initial damping (relative)", _pos),
        "speculate": Key("bool", True, "LM: evaluate a trial after an accepted step with its Jacobian "
                         "(saves the residual run an accepted step would repeat; same iterates up to round-off)"),
        "broyden": Key("bool", False, "LM: after an accepted step update the Jacobian by Broyden's rank-one "
                       "secant formula instead of recomputing it (exact Jacobian at the start, after a failed "
                       "secant step and to confirm convergence)"),
        # the statistical stopping tests (diffsph.fit.optimize.stopping): a further step could not matter
        "stop": Key("str", "statistical", "LM stopping tests: statistical (in the data's units, confirmed at the "
                    "loss's resolution; also the relative tol/gtol ones) | relative (tol/gtol only)",
                    choices=("statistical", "relative")),
        "stop_step": Key("float", 0.1, "LM: converged when the Gauss-Newton step is below this many standard "
                         "errors in every parameter", _pos),
        "stop_chi2": Key("float", 0.01, "LM: converged when the predicted chi^2 decrease is below this", _pos),
        "stop_resolution": Key("float", 0.3, "LM: central-difference step, in standard errors, of the Jacobian "
                               "that confirms a statistical stop (the loss's slope on the scale the data resolve)",
                               _pos),
        "stop_axes": Key("str", "principal", "LM: the directions of the confirming central differences: "
                         "principal (the covariance's principal axes, each at stop_resolution standard errors "
                         "along its own axis: a correlated pair's valley sampled at the valley's scale) | "
                         "coordinate (each parameter alone, at its marginal standard error)",
                         choices=("principal", "coordinate")),
        "stop_line_chi2": Key("float", 1.0, "LM: where the statistical test fails on the resolution Jacobian with a "
                              "predicted chi^2 decrease at most this, the loss is evaluated along the Gauss-Newton "
                              "step (1/8, 1/4, 1/2, 1): converged ('chi2_realised') if no point lowers chi^2 by "
                              "stop_chi2, else the best point is the next step; 0 switches the test off",
                              _nonneg),
    }


#: the registry: section -> key -> Key
FIT_SCHEMA: dict[str, dict[str, Key]] = {
    "fit": {
        "mode": Key("str", "frozen+coupled", "fidelity", choices=MODES),
        "burn_model": Key("str", "oh", "burn model", choices=("kv", "oh", "kin", "tot")),
        "window": Key("floats", [-0.5e-3, 4.0e-3], "fit window on the data clock [s]", _pair),
        "time_reference": Key("str", "reflection", "data time zero", choices=TIME_REFERENCES,
                              aliases=TIME_REFERENCE_ALIASES),
        "exposure": Key("float", 0.0, "camera exposure [s]", _nonneg),
        "fit_baseline": Key("bool", True, "fit a constant background"),
        "observable": Key("str", "burn_rate", "model intensity", choices=("burn_rate", "burn_rate_rad")),
        "history_dt": Key("float", 5e-6, "record spacing [s]", _pos),
        "chunk_dt": Key("float", 1e-4, "spacing of stored inert states [s]", _pos),
        "overrides": Key("strs", [], "scene overrides for every experiment"),
        "remat": Key("str", "step", "reverse-mode rematerialisation", choices=("none", "step", "two_level")),
        "step_schedule": Key("str", "held", "adaptive steps, coupled mode: 'held' replays the inert run's step "
                             "schedule at every parameter value (a smooth loss; every derivative mode), 'free' "
                             "chooses the steps afresh from each reactive run (the step count changes with the "
                             "parameters; values and forward mode only)", choices=("held", "free")),
        "cache": Key("bool", True, "cache inert histories on disk"),
        "description": Key("str", "", "free text"),
    },
    # lambda0: 0.3 for the first stage (it starts from Table 3 values; measured on all six shipped fits,
    # docs/fitting.md, end of "Methods"), 1.0 (minimize's own, robust from far starts) for the coupled polish
    "optimizer": _opt_keys(50, 1e-8, 1e-10, 0.3),
    "polish": _opt_keys(4, 1e-6, 1e-8, 1.0),
    # a global start before the first stage (diffsph.fit.start): none, or a coarse vmapped grid
    "start": {
        "method": Key("str", "none", "global start: none | grid (the loss on a coarse grid, LM from its best "
                      "basins)", choices=("none", "grid")),
        "mode": Key("str", "", "fidelity of the start grid: frozen | coupled ('' = the first stage's)",
                    choices=("", "frozen", "coupled")),
        "points": Key("int", 7, "grid points per free parameter (cell centres of its bounds)", _pos),
        "axes": Key("strs", [], "explicit axes NAME=LO:HI:N[:log] instead (every free parameter)"),
        "batch_size": Key("int", 0, "grid points per vmapped batch (0: 1024 frozen, 64 coupled)", _nonneg),
        "starts": Key("int", 1, "run the first stage from this many of the lowest basins; keep the best", _pos),
        "basin_dchi2": Key("float", 10.0, "flag another basin whose grid loss is within this chi^2 (units of "
                           "s^2) of the best grid point", _pos),
    },
    # the model's own resolution error as a noise term (diffsph.fit.model_error)
    "model_error": {
        "method": Key("str", "none", "none | resolution (before the final stage: the coupled curve at the fit's "
                      "dx and at model_error.dx, their Richardson estimate of the fit dx's error added to sigma "
                      "in quadrature)", choices=("none", "resolution")),
        "dx": Key("float", 0.0, "the comparison resolution [m] (0: half the fit's dx)", _nonneg),
        "order": Key("float", 1.0, "the observed convergence order p of the curve in dx", _pos),
        "spread": Key("int", 1, "running maximum of the estimated error over +-spread samples (timing shifts)",
                      _nonneg),
    },
    "uncertainty": {
        "kind": Key("str", "fisher", "covariance estimate", choices=("fisher", "sandwich")),
        "profile": Key("str", "auto", "profile-likelihood intervals (diffsph.fit.profile; ~10-20 inner fits per "
                       "parameter): auto (where the loss at the ends of a Gauss-Newton interval rises by more than "
                       "1.5^2 times or less than 1/1.5^2 times what the linearisation predicts, i.e. where the two "
                       "intervals would differ by more than 1.5x) | always (true) | never (false)",
                       choices=("auto", "always", "never")),
        "screen_factor": Key("float", 1.5, "profile = auto: the interval-width factor of the screen", _pos),
        "inflate": Key("str", "measured", "widen the reported intervals: measured (by the factor the twin-ensemble "
                       "coverage measured for this burn model and final-stage mode, diffsph.fit.uncertainty."
                       "COVERAGE_INFLATION; none where it was not measured) | none | factor (by inflate_factor)",
                       choices=("measured", "none", "factor")),
        "inflate_factor": Key("float", 1.0, "inflate = factor: the widening factor (>= 1)", _ge1),
    },
}

PARAM_KEYS = {
    "init": Key("float_or_floats", None, "start value(s)", required=True),
    "bounds": Key("floats", None, "[lo, hi]", required=True),
    "scale": Key("str", None, "transform", choices=("linear", "log")),
    "shared": Key("bool", None, "one value for all experiments"),
}

EXPERIMENT_KEYS = {
    "name": Key("str", None, "label", required=True),
    "scene": Key("str", None, "scene name or TOML file", required=True),
    "curve": Key("str", None, "measured curve file", required=True),
    "overrides": Key("strs", [], "scene overrides"),
    "T_ign": Key("float", None, "fixed or start T_ign [K]", _pos),
    "time_reference": Key("str", None, "data time zero", choices=TIME_REFERENCES, aliases=TIME_REFERENCE_ALIASES),
    "time_shift": Key("float", 0.0, "added to the file's times [s]"),
    "exposure": Key("float", None, "camera exposure [s]", _nonneg),
}

LOG_DEFAULT = ("K", "c2", "Z_hyb")


def _coerce(key: Key, value, where: str):
    """One fit-config value checked against its Key (the one coercer, :func:`diffsph.base.values.coerce`)."""
    return coerce(key.kind, value, where, choices=key.choices, check=key.check, nonempty=key.kind == "floats",
                  aliases=key.aliases)


def _label(where, src, *dotted) -> str:
    """The source to name in an error about the keys ``dotted``: the ``--set`` text that gave the first
    of them (``src``: dotted key -> "--set ..."), else the file."""
    for d in dotted:
        for k, lab in (src or {}).items():
            if k == d or k.startswith(d + ".") or d.startswith(k + "."):
                return lab
    return where


def _table(raw, name, keys, where, src=None):
    if not isinstance(raw, dict):
        raise ConfigError(f"{_label(where, src, name)}: [{name}] must be a table")
    out = {}
    for k, v in raw.items():
        if k not in keys:
            raise ConfigError(f"{_label(where, src, f'{name}.{k}')}: unknown key {name}.{k} (known: {', '.join(keys)})")
        out[k] = _coerce(keys[k], v, f"{_label(where, src, f'{name}.{k}')}: {name}.{k}")
    for k, key in keys.items():
        if k not in out:
            if key.required:
                raise ConfigError(f"{_label(where, src, name)}: {name}.{k} is required")
            out[k] = copy.deepcopy(key.default)
    return out


@dataclasses.dataclass(frozen=True)
class ParamDef:
    name: str  # canonical BurnParams field
    init: Any  # float or list (per experiment)
    lo: float
    hi: float
    scale: str
    shared: bool


@dataclasses.dataclass
class FitConfig:
    """A validated fit configuration (see the module docstring)."""

    path: Optional[str]
    text: str
    fit: dict
    burn: dict  # scene burn.* keys (without model/preset; preset expanded into values)
    params: list  # ParamDef, in file order
    optimizer: dict
    polish: dict
    uncertainty: dict
    experiments: list  # ExperimentSpec
    start: dict = dataclasses.field(default_factory=lambda: {k: copy.deepcopy(v.default)
                                                             for k, v in FIT_SCHEMA["start"].items()})
    model_error: dict = dataclasses.field(default_factory=lambda: {k: copy.deepcopy(v.default)
                                                                   for k, v in FIT_SCHEMA["model_error"].items()})

    @property
    def mode(self) -> str:
        return self.fit["mode"]

    @property
    def names(self) -> tuple:
        return tuple(p.name for p in self.params)

    def scene_overrides(self) -> list:
        """Overrides applied to every experiment's scene (:func:`diffsph.scenes.load.load_scene`): the
        resolution (``fit.overrides``, ``--set`` texts), then the burn section as typed values (numbers
        stay numbers: no text round trip)."""
        burn = {"model": self.fit["burn_model"], "preset": ""} | dict(self.burn)
        return list(self.fit["overrides"]) + [(f"{self.path}: [burn]", {"burn": burn})]

    def param_space(self):
        specs = [ParamSpec(p.name, p.init, p.lo, p.hi, p.scale, p.shared) for p in self.params]
        return ParamSpace(specs, n_experiments=len(self.experiments))

    def T_low(self) -> float:
        """The lowest ignition temperature the fit can take (where coupled runs start)."""
        for p in self.params:
            if p.name == "T_ign":
                return p.lo
        fixed = [e.T_ign for e in self.experiments if e.T_ign is not None]
        T = self.burn.get("T_ign", BurnParams().T_ign)
        return min(fixed + ([T] if len(fixed) < len(self.experiments) else []))

    def to_dict(self) -> dict:
        return dict(fit=self.fit, burn=self.burn, params=[dataclasses.asdict(p) for p in self.params],
                    optimizer=self.optimizer, polish=self.polish, uncertainty=self.uncertainty, start=self.start,
                    experiments=[dataclasses.asdict(e) for e in self.experiments])


def _set_nested(raw: dict, dotted: str, value, where: str) -> None:
    parts = dotted.split(".")
    d = raw
    for p in parts[:-1]:
        if p == "experiment":
            raise ConfigError(f"{where}: experiments cannot be overridden with --set; edit the file")
        nxt = d.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{where}: {'.'.join(parts[:-1])} is not a table")
        d = nxt
    d[parts[-1]] = value


def parse_override(text: str) -> tuple:
    """``section.key=value`` (TOML value, bare strings allowed) -> (dotted key, value)."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ConfigError(f"--set {text!r}: expected section.key=value (e.g. optimizer.max_iter=5)")
    lhs, rhs = text.split("=", 1)
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    return lhs.strip(), value


def load_fit_config(path, overrides=()) -> FitConfig:
    """Read, override (``section.key=value``) and validate a fit config file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"fit config {path} does not exist" if not p.exists() else f"fit config {path} is not a file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: cannot read: {e}") from None
    return parse_fit_config(text, str(p), base_dir=p.parent, overrides=overrides)


def parse_fit_config(text: str, where: str = "<fit config>", base_dir=None, overrides=()) -> FitConfig:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{where}: not valid TOML: {e}") from None
    src = {}  # dotted key -> the --set text that set it (errors name it instead of the file)
    for o in overrides:
        k, v = parse_override(o)
        _set_nested(raw, k, v, f"--set {o}")
        src[k] = f"--set {o}"
    base_dir = Path(base_dir) if base_dir is not None else Path(".")
    known = list(FIT_SCHEMA) + ["burn", "params", "experiment"]
    for sec in raw:
        if sec not in known:
            raise ConfigError(f"{_label(where, src, sec)}: unknown section [{sec}] (known: {', '.join(known)})")
    fit = _table(raw.get("fit", {}), "fit", FIT_SCHEMA["fit"], where, src)
    opt = _table(raw.get("optimizer", {}), "optimizer", FIT_SCHEMA["optimizer"], where, src)
    if fit["mode"] == "coupled" and "lambda0" not in (raw.get("optimizer") or {}):
        # the first stage is coupled: the polish's damping (0.3 on the rough coupled loss took 110
        # evaluations on the O&H twin against 42 with 1.0; docs/fitting.md "Methods")
        opt["lambda0"] = FIT_SCHEMA["polish"]["lambda0"].default
    pol = _table(raw.get("polish", {}), "polish", FIT_SCHEMA["polish"], where, src)
    unc_raw = raw.get("uncertainty", {})
    if isinstance(unc_raw, dict) and isinstance(unc_raw.get("profile"), bool):
        # the older boolean spelling: true = always, false = never
        unc_raw = dict(unc_raw, profile="always" if unc_raw["profile"] else "never")
    unc = _table(unc_raw, "uncertainty", FIT_SCHEMA["uncertainty"], where, src)
    start = _table(raw.get("start", {}), "start", FIT_SCHEMA["start"], where, src)
    merr = _table(raw.get("model_error", {}), "model_error", FIT_SCHEMA["model_error"], where, src)
    burn = _burn_section(raw.get("burn", {}), where, src)
    span = fit["window"][1] - fit["window"][0]
    for key, limit, what in (("exposure", span, "the fit window"), ("history_dt", 0.1 * span, "a tenth of the fit window")):
        if fit[key] > limit:
            raise ConfigError(f"{_label(where, src, 'fit.' + key, 'fit.window')}: fit.{key} = {fit[key]:g} s is longer "
                              f"than {what} ({limit:g} s)")
    stages = ("optimizer",) + (("polish",) if fit["mode"] == "frozen+coupled" else ())
    for name, s in zip(stages, (opt, pol)):
        if s["method"] == "optx-lm":  # refused here, before any run, when the extra is missing
            require("optx", f"{_label(where, src, name + '.method')}: {name}.method = \"optx-lm\"")

    exps_raw = raw.get("experiment")
    if exps_raw is None:
        raise ConfigError(f"{where}: no [[experiment]] given")
    if not isinstance(exps_raw, list) or not all(isinstance(e, dict) for e in exps_raw):
        raise ConfigError(f"{where}: experiment must be an array of tables ([[experiment]])")
    experiments, seen = [], set()
    for i, e in enumerate(exps_raw):
        t = _table(e, f"experiment[{i}]", EXPERIMENT_KEYS, where)
        if t["name"] in seen:
            raise ConfigError(f"{where}: experiment[{i}].name {t['name']!r} is used twice")
        seen.add(t["name"])
        scene = t["scene"]
        sp = base_dir / scene
        if scene.endswith(".toml"):
            if not sp.is_file():
                raise ConfigError(f"{where}: experiment[{i}].scene: file {sp} does not exist")
            scene = str(sp)
        curve = t["curve"]
        file_part = curve.split(":/", 1)[0] if ":/" in curve else curve
        cp = Path(file_part)
        if not cp.is_absolute():
            cp = base_dir / cp
            curve = str(base_dir / curve)
        experiments.append(ExperimentSpec(
            name=t["name"], scene=scene, curve=curve, overrides=tuple(t["overrides"]), T_ign=t["T_ign"],
            time_reference=t["time_reference"] or fit["time_reference"], time_shift=t["time_shift"],
            exposure=fit["exposure"] if t["exposure"] is None else t["exposure"]))
    n_exp = len(experiments)

    params_raw = raw.get("params", {})
    if not isinstance(params_raw, dict):
        raise ConfigError(f"{_label(where, src, 'params')}: [params] must be a table of [params.NAME] tables")
    if not params_raw:
        raise ConfigError(f"{where}: no free parameters: add at least one [params.NAME] table "
                          f"(NAME one of {', '.join(PARAM_NAMES)})")
    params, names = [], set()
    for name, tbl in params_raw.items():
        here = _label(where, src, f"params.{name}")
        canon = canonical_name(name)
        if canon is None:
            alias = ", ".join(a for a, c in ALIASES.items() if c)
            raise ConfigError(f"{here}: [params.{name}]: unknown parameter {name!r} "
                              f"(known: {', '.join(PARAM_NAMES)}; aliases {alias})")
        if canon in names:
            raise ConfigError(f"{here}: [params.{name}]: parameter {canon} is given twice")
        names.add(canon)
        t = _table(tbl, f"params.{name}", PARAM_KEYS, where, src)
        if len(t["bounds"]) != 2 or not t["bounds"][0] < t["bounds"][1]:
            raise ConfigError(f"{here}: params.{name}.bounds = {t['bounds']} must be [lo, hi] with lo < hi")
        lo, hi = t["bounds"]
        scale = t["scale"] or ("log" if canon in LOG_DEFAULT else "linear")
        if scale == "log" and lo <= 0:
            raise ConfigError(f"{here}: params.{name}: scale = \"log\" needs bounds > 0, got lo = {lo:g}")
        shared = t["shared"] if t["shared"] is not None else (canon != "T_ign" or n_exp == 1)
        init = t["init"]
        if isinstance(init, list):
            if shared and len(init) != 1:
                raise ConfigError(f"{here}: params.{name}.init: a shared parameter takes one value, got {len(init)}")
            if not shared and len(init) not in (1, n_exp):
                raise ConfigError(f"{here}: params.{name}.init: give one value or {n_exp} (one per experiment), "
                                  f"got {len(init)}")
            vals = init
        else:
            vals = [init]
        for v in vals:
            if not lo < v < hi:
                raise ConfigError(f"{here}: params.{name}: init {v:g} lies outside bounds [{lo:g}, {hi:g}] "
                                  "(it must be strictly inside)")
        if not shared and canon == "T_ign" and not isinstance(init, list):
            # per-experiment starts from the experiments' T_ign where given
            per = [e.T_ign if e.T_ign is not None else init for e in experiments]
            for e, v in zip(experiments, per):
                if not lo < v < hi:
                    raise ConfigError(f"{here}: experiment {e.name!r}: T_ign = {v:g} (the start of params.{name}) "
                                      f"lies outside bounds [{lo:g}, {hi:g}]")
            init = per if n_exp > 1 else per[0]
        elif isinstance(init, list) and len(init) == 1:
            init = init[0]
        params.append(ParamDef(canon, init, float(lo), float(hi), scale, bool(shared)))
    if start["method"] == "grid":
        start_axes(ParamSpace([ParamSpec(p.name, p.init, p.lo, p.hi, p.scale, p.shared) for p in params],
                              n_experiments=n_exp), start)
    return FitConfig(path=where, text=text, fit=fit, burn=burn, params=params, optimizer=opt, polish=pol,
                     uncertainty=unc, experiments=experiments, start=start, model_error=merr)


def _burn_section(raw, where, src=None) -> dict:
    """The [burn] table as scene burn.* values (preset expanded into the parameter values)."""
    if not isinstance(raw, dict):
        raise ConfigError(f"{_label(where, src, 'burn')}: [burn] must be a table")
    keys = {k for k in SCHEMA["burn"] if k != "model"}
    out = {}
    for k, v in raw.items():
        lab = _label(where, src, f"burn.{k}")
        if k == "model":
            raise ConfigError(f"{lab}: burn.model: give the burn model as fit.burn_model")
        if k not in keys:
            raise ConfigError(f"{lab}: unknown key burn.{k} (known: {', '.join(sorted(keys))})")
        out[k] = coerce_key("burn", k, v, lab)
    name = out.pop("preset", "")
    where = _label(where, src, "burn.preset")
    if name:
        if name not in PRESETS and not str(name).isdigit():
            raise ConfigError(f"{where}: burn.preset = {name!r} is not one of {', '.join(PRESETS)}")
        try:
            pr = preset(name)
        except KeyError:
            raise ConfigError(f"{where}: burn.preset = {name!r} is not one of {', '.join(PRESETS)}") from None
        for f in BurnParams._fields:
            out.setdefault(f, float(getattr(pr, f)))
    return out
