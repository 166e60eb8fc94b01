"""Loading, merging and validating scene configurations (human-readable TOML).

A config is a nested dict ``{section: {key: value}}`` checked against :data:`diffsph.scenes.schema.SCHEMA`.
Built-in scenes live in ``diffsph/scenes/*.toml`` (this package); ``load_scene(name_or_path, overrides)`` returns the
fully resolved config (defaults filled in) or raises :class:`ConfigError` naming the problem.
"""
from __future__ import annotations

import copy
import tomllib
from importlib import resources
from pathlib import Path

from ..base.errors import ConfigError
from ..base.values import coerce
from ..physics import COLLISION_LAWS, DRAG_LAWS, HEAT_LAWS, VISCOSITY_LAWS
from .schema import SCHEMA


def builtin_scenes() -> list[str]:
    files = resources.files("diffsph") / "scenes"
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def _read_toml(text: str, where: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{where}: not valid TOML: {e}") from None


def coerce_key(section: str, key: str, value, where: str):
    """One scene value checked against its schema Field (:func:`diffsph.base.values.coerce`)."""
    f = SCHEMA[section][key]
    return coerce(f.kind, value, f"{where}: {section}.{key}", choices=f.choices, check=f.check)


def merge(base: dict, extra: dict, where: str) -> dict:
    out = copy.deepcopy(base)
    for section, table in extra.items():
        if section not in SCHEMA:
            raise ConfigError(f"{where}: unknown section [{section}] (known: {', '.join(SCHEMA)})")
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: [{section}] must be a table")
        for key, value in table.items():
            if key not in SCHEMA[section]:
                raise ConfigError(f"{where}: unknown key {section}.{key} (known: {', '.join(SCHEMA[section])})")
            out.setdefault(section, {})[key] = coerce_key(section, key, value, where)
    return out


def defaults() -> dict:
    return {s: {k: copy.deepcopy(f.default) for k, f in fields.items()} for s, fields in SCHEMA.items()}


def parse_override(text: str) -> dict:
    """``section.key=value`` with a TOML value (strings may be bare) -> ``{section: {key: value}}``."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ConfigError(f"--set {text!r}: expected section.key=value")
    lhs, rhs = text.split("=", 1)
    section, key = lhs.strip().split(".", 1)
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    return {section: {key: value}}


def load_scene(name_or_path: str, overrides: list | tuple = ()) -> dict:
    """Resolve a built-in scene name or a TOML path, apply the overrides in order and validate.

    Each override is a ``--set`` text ``"section.key=value"`` (TOML value) or a pair
    ``(label, {section: {key: value}})`` of typed values (how the fit config hands its burn section
    to the scene: numbers stay numbers); ``label`` names the source in error messages.
    """
    if not str(name_or_path).strip():
        raise ConfigError("no scene given: a built-in scene name (`diffsph scenes`) or a TOML file")
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.exists():
            raise ConfigError(f"scene file {name_or_path} does not exist")
        if not p.is_file():
            raise ConfigError(f"scene {name_or_path}: not a file")
        try:
            text, where = p.read_text(encoding="utf-8"), str(p)
        except (OSError, UnicodeDecodeError) as e:
            raise ConfigError(f"scene file {name_or_path}: cannot read it as TOML text ({e})") from None
    else:
        f = resources.files("diffsph") / "scenes" / f"{name_or_path}.toml"
        if not f.is_file():
            raise ConfigError(f"unknown scene {name_or_path!r} (built-in: {', '.join(builtin_scenes())})")
        text, where = f.read_text(), f"scene {name_or_path}"
    raw = _read_toml(text, where)
    if not isinstance(raw.get("scene"), dict) or "kind" not in raw["scene"]:
        # a file without it silently became the default Riemann problem with equal states
        raise ConfigError(f"{where}: a scene file must name its kind in a [scene] table "
                          f"(kind = {' | '.join(SCHEMA['scene']['kind'].choices)}); "
                          "start from `diffsph show sod > my.toml`")
    cfg = merge(defaults(), raw, where)
    for o in overrides:
        if isinstance(o, str):
            cfg = merge(cfg, parse_override(o), f"--set {o}")
        else:
            label, table = o
            cfg = merge(cfg, table, label)
    validate(cfg)
    return cfg


def validate(cfg: dict) -> None:
    """Cross-field physical checks (single fields are checked while merging)."""
    d = cfg["domain"]
    if not d["x_max"] > d["x_min"]:
        raise ConfigError(f"domain: zero or negative length (x_min={d['x_min']}, x_max={d['x_max']})")
    kind = cfg["scene"]["kind"]
    if kind in ("riemann", "tube") and not d["x_min"] < d["x_membrane"] < d["x_max"]:
        raise ConfigError(f"domain.x_membrane = {d['x_membrane']} lies outside the tube [{d['x_min']}, {d['x_max']}]")
    if (d["left"] == "periodic") != (d["right"] == "periodic"):
        raise ConfigError("domain: periodic boundaries must be periodic at both ends")
    s = cfg["sensors"]
    if len(s["names"]) != len(s["positions"]):
        raise ConfigError(f"sensors: {len(s['names'])} names but {len(s['positions'])} positions")
    for n, x in zip(s["names"], s["positions"]):
        if not d["x_min"] <= x <= d["x_max"]:
            raise ConfigError(f"sensor {n} at x = {x} m lies outside the tube [{d['x_min']}, {d['x_max']}]")
    n = cfg["numerics"]
    if n["particles"] == 0 and n["dx"] == 0:
        raise ConfigError("numerics: set particles or dx")
    for x0, x1, fac in n["refine"]:
        if fac < 1 or fac & (fac - 1):
            raise ConfigError(f"numerics.refine: factor {fac} must be a power of two")
        if not x0 < x1:
            raise ConfigError(f"numerics.refine: zone [{x0}, {x1}] is empty")
    c = cfg["cloud"]
    if c["enabled"]:
        if not (d["x_min"] <= c["x0"] < c["x1"] <= d["x_max"]):
            raise ConfigError(f"cloud [{c['x0']}, {c['x1']}] must be a non-empty interval inside the tube")
    if c["enabled"]:
        known = {"drag": list(DRAG_LAWS) + ["off"], "heat": list(HEAT_LAWS) + ["off"],
                 "viscosity": list(VISCOSITY_LAWS), "collision_law": list(COLLISION_LAWS)}
        for key, names in known.items():
            if cfg["coupling"][key] not in names:
                raise ConfigError(f"coupling.{key} = {cfg['coupling'][key]!r} is not one of {', '.join(names)}")
        if cfg["coupling"]["packing"] and d["left"] == "periodic":
            raise ConfigError("coupling.packing is not supported in a periodic tube (domain.left/right = 'periodic')")
        if cfg["coupling"]["packing"] and cfg["numerics"]["cloud_particles"] > 4000:
            raise ConfigError(f"coupling.packing: numerics.cloud_particles = {cfg['numerics']['cloud_particles']} "
                              "exceeds 4000 (the constraint costs O(M^2) memory per step)")
        if cfg["coupling"]["drag"] == "constant" and cfg["coupling"]["drag_constant"] <= 0:
            raise ConfigError("coupling.drag = 'constant' needs coupling.drag_constant > 0")
    if cfg["burn"]["model"] != "none" and not c["enabled"]:
        raise ConfigError("burn.model is set but the scene has no cloud (cloud.enabled = false)")
