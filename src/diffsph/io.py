"""Run output files (HDF5), the config TOML writer, and table exports (CSV columns).

Layout of a run file (documented in ``docs/output_format.md``)::

    /                      attrs: format="diffsph-run", format_version, diffsph_version, scene, kind,
                                  created (ISO 8601, UTC), units (a note), meta (JSON of setup.meta)
    /config                attrs: json (the resolved config)       dataset: toml (the same, as TOML)
    /summary               attrs: json (the whole summary) + one attr per scalar entry
    /records/<name>        (n_records, ...) with attr units; row 0 at t = 0
    /sensors/names         (n_sensors,) strings          /sensors/positions (n_sensors,) [m]
    /snapshots/<name>      (n_snapshots, N) with attr units; /snapshots/t (n_snapshots,)
    /trajectories/t, shock_x, contact_x   (n_records,) the x-t diagram data

:func:`write_result` writes atomically (temp file in the target directory, then ``os.replace``);
:func:`read_result` returns a plain dict and raises :class:`DiffsphError` for anything that is not a
well-formed diffsph file.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
from pathlib import Path

import numpy as np

from .errors import DiffsphError
from .atomic import atomic_path

FORMAT = "diffsph-run"
FORMAT_VERSION = 1

UNITS_NOTE = ("SI units (m, s, kg, Pa, K); per-unit-area totals for the 1D tube. The riemann benchmark "
              "scenes (sod, lax, sod123) are dimensionless: their units attrs name the SI unit only by convention.")

#: units of the known record and snapshot names; anything else is written with units "" (unknown)
RECORD_UNITS = {
    "t": "s",
    "p_sensors": "Pa",
    "T_sensors": "K",
    "mass": "kg/m^2",
    "energy": "J/m^2",
    "max_Tg": "K",
    "shock_x": "m",
    "contact_x": "m",
    "err_code": "1",
    "max_Td": "K",
    "max_dv": "m/s",
    "max_dT": "K",
    "dust_mass": "kg/m^2",
    "burn_rate": "kg/(m^2 s)",
    "burn_rate_rad": "kg K^4/(m^2 s)",
}
SNAPSHOT_UNITS = {
    "t": "s",
    "x": "m",
    "rho": "kg/m^3",
    "v": "m/s",
    "p": "Pa",
    "T": "K",
    "dust_x": "m",
    "dust_v": "m/s",
    "dust_T": "K",
    "dust_m": "kg/m^2",
    "dust_g": "1",
}


# --------------------------------------------------------------------------------------------- JSON


def jsonable(obj):
    """Convert numpy scalars/arrays to Python values and non-finite floats to None (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if obj is None or isinstance(obj, str):
        return obj
    if hasattr(obj, "shape") and hasattr(obj, "dtype"):  # a JAX array
        return jsonable(np.asarray(obj))
    return str(obj)


def dumps(obj, **kw) -> str:
    return json.dumps(jsonable(obj), allow_nan=False, **kw)


# --------------------------------------------------------------------------------------------- TOML


def _toml_key(k: str) -> str:
    if k and all(c.isalnum() or c in "_-" for c in k):
        return k
    return json.dumps(k)


def _toml_value(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(v, str):
        return json.dumps(v)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def to_toml(cfg: dict, header: str = "") -> str:
    """A ``{section: {key: value}}`` config as TOML text (``tomllib.loads`` gives it back)."""
    lines = [f"# {h}" for h in header.splitlines()] if header else []
    for section, table in cfg.items():
        if lines:
            lines.append("")
        lines.append(f"[{_toml_key(section)}]")
        for k, v in table.items():
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------- write


def _scalar_attrs(summary: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in summary.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_scalar_attrs(v, name + "."))
        elif isinstance(v, (bool, np.bool_)):
            out[name] = np.bool_(v)
        elif isinstance(v, (int, float, np.integer, np.floating)):
            out[name] = v
        elif isinstance(v, str):
            out[name] = v
    return out


def _put(group, name, arr, units):
    a = np.asarray(arr)
    kw = dict(compression="gzip", compression_opts=4, shuffle=True) if a.size >= 4096 else {}
    ds = group.create_dataset(name, data=a, **kw)
    ds.attrs["units"] = units
    return ds


def _write(f, result) -> None:
    import h5py

    from . import __version__

    cfg, summary = result.cfg, result.summary
    meta = getattr(result.setup, "meta", {}) if result.setup is not None else {}
    f.attrs["format"] = FORMAT
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["diffsph_version"] = __version__
    f.attrs["scene"] = str(cfg["scene"]["name"])
    f.attrs["kind"] = str(cfg["scene"]["kind"])
    f.attrs["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    f.attrs["units"] = UNITS_NOTE
    f.attrs["meta"] = dumps(meta)

    g = f.create_group("config")
    g.attrs["json"] = dumps(cfg)
    g.create_dataset("toml", data=to_toml(cfg), dtype=h5py.string_dtype())

    g = f.create_group("summary")
    g.attrs["json"] = dumps(summary)
    for k, v in _scalar_attrs(summary).items():
        g.attrs[k] = v

    g = f.create_group("records")
    for name, arr in result.records.items():
        _put(g, name, arr, RECORD_UNITS.get(name, ""))

    g = f.create_group("sensors")
    names = list(cfg["sensors"]["names"])
    g.create_dataset("names", data=np.array(names, dtype=object), dtype=h5py.string_dtype())
    _put(g, "positions", np.asarray(cfg["sensors"]["positions"], dtype=np.float64), "m")

    g = f.create_group("snapshots")
    for name, arr in result.snapshots.items():
        _put(g, name, arr, SNAPSHOT_UNITS.get(name, ""))

    g = f.create_group("trajectories")
    g.attrs["note"] = ("x-t diagram: shock_x is the steepest pressure jump, contact_x the contact surface "
                       "(NaN where undefined); copies of the /records columns")
    for name in ("t", "shock_x", "contact_x"):
        if name in result.records:
            _put(g, name, result.records[name], RECORD_UNITS[name])


def write_result(path, result) -> Path:
    """Write a :class:`diffsph.api.RunResult` to ``path`` atomically; no file is left on failure."""
    import h5py

    path = Path(path)
    d = path.parent if str(path.parent) else Path(".")
    if not d.is_dir():
        raise DiffsphError(f"cannot write {path}: directory {d} does not exist")
    if path.is_dir():
        raise DiffsphError(f"cannot write {path}: it is a directory")
    try:
        with atomic_path(path, ".tmp") as tmp, h5py.File(tmp, "w") as f:
            _write(f, result)
    except OSError as e:
        raise DiffsphError(f"cannot write {path}: {e}") from None
    return path


# --------------------------------------------------------------------------------------------- read


def _str(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def _attr_value(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def read_result(path) -> dict:
    """Read a run file into a plain dict::

        {"path", "format_version", "diffsph_version", "scene", "kind", "created", "units_note",
         "meta": dict, "config": dict, "config_toml": str, "summary": dict,
         "records": {name: array}, "snapshots": {name: array}, "units": {"records": {...}, "snapshots": {...}},
         "sensors": {"names": [str], "positions": array}, "trajectories": {name: array}}
    """
    import h5py

    path = Path(path)
    if not path.exists():
        raise DiffsphError(f"{path}: no such file")
    if path.is_dir():
        raise DiffsphError(f"{path}: is a directory, not a diffsph output file")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise DiffsphError(f"{path}: not an HDF5 file (expected a diffsph output file)") from None
    try:
        with f:
            return _read(f, path)
    except DiffsphError:
        raise
    except (KeyError, ValueError, TypeError, OSError, json.JSONDecodeError) as e:
        raise DiffsphError(f"{path}: malformed diffsph file ({type(e).__name__}: {e})") from None


def _read(f, path) -> dict:
    if _str(f.attrs.get("format", "")) != FORMAT:
        raise DiffsphError(f"{path}: not a diffsph output file (no format = {FORMAT!r} attribute)")
    ver = int(f.attrs.get("format_version", 0))
    if ver > FORMAT_VERSION:
        raise DiffsphError(f"{path}: format version {ver} is newer than this diffsph reads ({FORMAT_VERSION})")
    for grp in ("config", "summary", "records", "sensors", "snapshots"):
        if grp not in f:
            raise DiffsphError(f"{path}: malformed diffsph file: missing group /{grp}")
    for ds in ("records/t", "snapshots/t"):
        if ds not in f:
            raise DiffsphError(f"{path}: malformed diffsph file: missing dataset /{ds}")
    out = dict(
        path=str(path),
        format_version=ver,
        diffsph_version=_str(f.attrs.get("diffsph_version", "")),
        scene=_str(f.attrs.get("scene", "")),
        kind=_str(f.attrs.get("kind", "")),
        created=_str(f.attrs.get("created", "")),
        units_note=_str(f.attrs.get("units", "")),
        meta=json.loads(_str(f.attrs.get("meta", "{}"))),
        config=json.loads(_str(f["config"].attrs["json"])),
        config_toml=_str(f["config/toml"][()]) if "toml" in f["config"] else "",
        summary=json.loads(_str(f["summary"].attrs["json"])),
        summary_attrs={k: _attr_value(v) for k, v in f["summary"].attrs.items() if k != "json"},
        records={}, snapshots={}, trajectories={}, units={"records": {}, "snapshots": {}},
    )
    for key in ("records", "snapshots"):
        for name, ds in f[key].items():
            out[key][name] = ds[()]
            out["units"][key][name] = _str(ds.attrs.get("units", ""))
    if "trajectories" in f:
        out["trajectories"] = {name: ds[()] for name, ds in f["trajectories"].items()}
    names = [_str(n) for n in f["sensors/names"][()]] if "names" in f["sensors"] else []
    pos = f["sensors/positions"][()] if "positions" in f["sensors"] else np.zeros(0)
    if len(names) != len(pos):
        raise DiffsphError(f"{path}: malformed diffsph file: {len(names)} sensor names but {len(pos)} positions")
    out["sensors"] = {"names": names, "positions": np.asarray(pos, dtype=np.float64)}
    n_rec = len(out["records"]["t"])
    for name, a in out["records"].items():
        if a.shape[:1] != (n_rec,):
            raise DiffsphError(f"{path}: malformed diffsph file: /records/{name} has {a.shape[:1]} rows, "
                               f"/records/t has {n_rec}")
    ps = out["records"].get("p_sensors")
    if ps is not None and (ps.ndim != 2 or ps.shape[1] != len(names)):
        raise DiffsphError(f"{path}: malformed diffsph file: /records/p_sensors is {ps.shape} for {len(names)} sensors")
    n_snap = len(out["snapshots"]["t"])
    for name, a in out["snapshots"].items():
        if a.shape[:1] != (n_snap,):
            raise DiffsphError(f"{path}: malformed diffsph file: /snapshots/{name} has {a.shape[:1]} rows, "
                               f"/snapshots/t has {n_snap}")
    return out


# --------------------------------------------------------------------------------------------- exports
#
# An export kind is a function ``(data, time) -> (header, columns)``: ``data`` is what read_result
# returned, ``time`` the requested snapshot time (None = last), ``header`` the CSV column names and
# ``columns`` equally long 1D arrays. Register it in EXPORTS (selected by ``--phase`` / ``--sensors``)
# or in CURVES (selected by ``--curve NAME``).


def nearest_snapshot(data: dict, time: float | None) -> int:
    t = np.asarray(data["snapshots"]["t"])
    if len(t) == 0:
        raise DiffsphError(f"{data['path']}: the file holds no snapshots")
    if time is None:
        return len(t) - 1
    return int(np.argmin(np.abs(t - time)))


def _need(data, group, names, what):
    missing = [n for n in names if n not in data[group]]
    if missing:
        raise DiffsphError(f"{data['path']}: {what} (missing /{group}/{', '.join(missing)})")
    return [data[group][n] for n in names]


def export_gas(data, time):
    i = nearest_snapshot(data, time)
    cols = _need(data, "snapshots", ["x", "rho", "v", "p", "T"], "no gas snapshots in this file")
    return ["x_m", "rho_kg_m3", "v_m_s", "p_Pa", "T_K"], [c[i] for c in cols]


def export_dust(data, time):
    cols = _need(data, "snapshots", ["dust_x", "dust_v", "dust_T", "dust_m", "dust_g"],
                 "no particle (dust) data in this file: the scene has no cloud")
    i = nearest_snapshot(data, time)
    return ["x_m", "v_m_s", "T_K", "m_kg_m2", "ignition"], [c[i] for c in cols]


def export_sensors(data, time):
    names = data["sensors"]["names"]
    if not names:
        raise DiffsphError(f"{data['path']}: the scene has no sensors")
    t, p = _need(data, "records", ["t", "p_sensors"], "no sensor records in this file")
    return ["time_s"] + [f"{n}_Pa" for n in names], [t] + [p[:, j] for j in range(len(names))]


def curve_temperatures(data, time):
    """Maximum gas (and particle) temperature against time: the data of Fig. 4."""
    names = ["max_Tg"] + (["max_Td"] if "max_Td" in data["records"] else [])
    cols = _need(data, "records", ["t"] + names, "no temperature records in this file")
    return ["time_s"] + [f"{n}_K" for n in names], cols


def curve_trajectories(data, time):
    """Shock and contact positions against time: the data of the x-t diagram (Fig. 2)."""
    cols = _need(data, "records", ["t", "shock_x", "contact_x"], "no trajectory records in this file")
    return ["time_s", "shock_x_m", "contact_x_m"], cols


EXPORTS = {"gas": export_gas, "dust": export_dust, "sensors": export_sensors}
def curve_intensity(data, time):
    """Burning-intensity curve, ``time_s,intensity``, time zero at the incident shock's reflection:
    the format the fitter reads (see cli_export_curve.py)."""
    from .cli_export_curve import curve_intensity as _ci

    return _ci(data, time)


CURVES = {"temperatures": curve_temperatures, "trajectories": curve_trajectories, "intensity": curve_intensity}


def write_csv(stream, header, columns, fmt: str = ".10g") -> int:
    """Write columns as CSV; returns the number of data rows."""
    cols = [np.asarray(c).ravel() for c in columns]
    n = len(cols[0]) if cols else 0
    if any(len(c) != n for c in cols):
        raise DiffsphError("export: columns of unequal length")
    stream.write(",".join(header) + "\n")
    for r in range(n):
        stream.write(",".join(format(float(c[r]), fmt) for c in cols) + "\n")
    return n
