"""Run output files (HDF5): the one format of ``diffsph run --out``, read back by ``plot``, ``export``
and the camera tools.

Layout of a run file (documented in ``docs/output_format.md``)::

    /                      attrs: format="diffsph-run", format_version, diffsph_version, scene, kind,
                                  created (ISO 8601, UTC), units (a note), meta (JSON of setup.meta)
    /config                attrs: json (the resolved config)       dataset: toml (the same, as TOML)
    /summary               attrs: json (the whole summary) + one attr per scalar entry
    /records/<name>        (n_records, ...) with attrs units, long_name; row 0 at t = 0
    /sensors/names         (n_sensors,) strings          /sensors/positions (n_sensors,) [m]
    /snapshots/<name>      (n_snapshots, N) with attrs units, long_name; /snapshots/t (n_snapshots,)
    /trajectories/t, shock_x, contact_x   (n_records,) the x-t diagram data

Format version 2 makes each group a netCDF-4 style labelled data set (``xarray.open_dataset(path,
group="records", engine="h5netcdf")``): HDF5 dimension scales ``t`` (the group's time), ``sensor``,
``particle`` (gas particle index) and ``parcel`` (cloud particle index, ordered by identity in the
records, along x in the snapshots) are attached to every dataset's axes, and every dataset carries
``units`` and ``long_name``. Version 1 files (no scales) are read alike.

:func:`write_result` writes atomically (temp file in the target directory, then ``os.replace``);
:func:`read_result` returns a plain dict and raises :class:`DiffsphError` for anything that is not a
well-formed diffsph file.
"""
from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..base.atomic import atomic_h5
from ..base.errors import DiffsphError
from ..base.text import dumps, to_toml

FORMAT = "diffsph-run"
FORMAT_VERSION = 2

#: the index dimension scales of version 2 (not data: :func:`read_result` skips them)
INDEX_SCALES = ("sensor", "particle", "parcel")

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
    "max_a_drag": "m/s^2",
    "max_a_coll": "m/s^2",
    "dust_mass": "kg/m^2",
    "burn_rate": "kg/(m^2 s)",
    "burn_rate_rad": "kg/(m^2 s)",  # the burn rate weighted by the dimensionless (T_d/1000 K)^4
    "parcel_x": "m",
    "parcel_T": "K",
    "parcel_rate": "kg/(m^2 s)",
    "burning_fraction": "1",
}
#: long names of the known records and snapshots (the ``long_name`` attribute)
LONG_NAMES = {
    "t": "time since the membrane rupture",
    "p_sensors": "gas pressure at the sensors",
    "T_sensors": "gas temperature at the sensors",
    "mass": "total mass per unit area",
    "energy": "total energy per unit area",
    "max_Tg": "maximum gas temperature",
    "shock_x": "shock position (steepest pressure jump)",
    "contact_x": "contact surface position",
    "err_code": "error bit flags (0 = healthy)",
    "max_Td": "maximum particle temperature",
    "max_dv": "maximum gas-particle velocity difference",
    "max_dT": "maximum gas-particle temperature difference",
    "dust_mass": "particle mass per unit area",
    "burn_rate": "cloud burn rate",
    "burn_rate_rad": "cloud burn rate weighted by (T_d / 1000 K)^4",
    "parcel_x": "parcel position",
    "parcel_T": "parcel temperature",
    "parcel_rate": "parcel burn rate",
    "x": "gas particle position",
    "rho": "gas density",
    "v": "gas velocity",
    "p": "gas pressure",
    "T": "gas temperature",
    "dust_x": "parcel position",
    "dust_v": "parcel velocity",
    "dust_T": "parcel temperature",
    "dust_m": "parcel mass per unit area",
    "dust_g": "parcel ignition state (0..1)",
    "positions": "sensor position",
    "burning_fraction": "fraction of the cloud's parcels that burn",
    "dust_pid": "parcel identity",
    "names": "sensor name",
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
    "dust_pid": "1",
}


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


def _put(group, name, arr, units, long_name=None):
    a = np.asarray(arr)
    kw = dict(compression="gzip", compression_opts=4, shuffle=True) if a.size >= 4096 else {}
    ds = group.create_dataset(name, data=a, **kw)
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name or LONG_NAMES.get(name, name)
    return ds


def _scale(group, name, n, long_name):
    """An index dimension scale ``name`` = 0..n-1 in ``group`` (created once)."""
    if name not in group:
        d = group.create_dataset(name, data=np.arange(n, dtype=np.int64))
        d.attrs["units"] = "1"
        d.attrs["long_name"] = long_name
        d.make_scale(name)
    return group[name]


_SCALE_NAMES = {"sensor": "sensor index", "particle": "gas particle index", "parcel": "parcel (cloud particle) index"}


def _label_dims(group, second) -> None:
    """Make ``group/t`` the time scale and attach it and the index scales (``second(name) -> scale
    name``) to every dataset of ``group``."""
    t = group["t"]
    t.make_scale("t")
    for name, ds in list(group.items()):
        if name == "t" or name in INDEX_SCALES:
            continue
        ds.dims[0].attach_scale(t)
        if ds.ndim >= 2:
            sc = _scale(group, second(name), ds.shape[1], _SCALE_NAMES[second(name)])
            ds.dims[1].attach_scale(sc)


def _write(f, result) -> None:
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
    d = g.create_dataset("toml", data=to_toml(cfg), dtype=h5py.string_dtype())
    d.attrs["units"] = ""
    d.attrs["long_name"] = "the resolved scene config as TOML"

    g = f.create_group("summary")
    g.attrs["json"] = dumps(summary)
    for k, v in _scalar_attrs(summary).items():
        g.attrs[k] = v

    g = f.create_group("records")
    for name, arr in result.records.items():
        _put(g, name, arr, RECORD_UNITS.get(name, ""))
    _label_dims(g, lambda name: "sensor" if name.endswith("_sensors") else "parcel")

    g = f.create_group("sensors")
    names = list(cfg["sensors"]["names"])
    sc = _scale(g, "sensor", len(names), _SCALE_NAMES["sensor"])
    d = g.create_dataset("names", data=np.array(names, dtype=object), dtype=h5py.string_dtype())
    d.attrs["units"] = ""
    d.attrs["long_name"] = LONG_NAMES["names"]
    d.dims[0].attach_scale(sc)
    _put(g, "positions", np.asarray(cfg["sensors"]["positions"], dtype=np.float64), "m").dims[0].attach_scale(sc)

    g = f.create_group("snapshots")
    for name, arr in result.snapshots.items():
        _put(g, name, arr, SNAPSHOT_UNITS.get(name, ""))
    _label_dims(g, lambda name: "parcel" if name.startswith("dust_") else "particle")

    g = f.create_group("trajectories")
    g.attrs["note"] = ("x-t diagram: shock_x is the steepest pressure jump, contact_x the contact surface "
                       "(NaN where undefined); copies of the /records columns")
    for name in ("t", "shock_x", "contact_x"):
        if name in result.records:
            _put(g, name, result.records[name], RECORD_UNITS[name])
    if "t" in g:
        _label_dims(g, lambda name: "parcel")


def write_result(path, result) -> Path:
    """Write a :class:`diffsph.host.api.RunResult` to ``path`` atomically; no file is left on failure."""
    path = Path(path)
    d = path.parent if str(path.parent) else Path(".")
    if not d.is_dir():
        raise DiffsphError(f"cannot write {path}: directory {d} does not exist")
    if path.is_dir():
        raise DiffsphError(f"cannot write {path}: it is a directory")
    try:
        atomic_h5(path, lambda f: _write(f, result), ".tmp")
    except OSError as e:
        raise DiffsphError(f"cannot write {path}: {e.strerror or e}") from None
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
            if name in INDEX_SCALES:
                continue
            out[key][name] = ds[()]
            out["units"][key][name] = _str(ds.attrs.get("units", ""))
    if "trajectories" in f:
        out["trajectories"] = {name: ds[()] for name, ds in f["trajectories"].items() if name not in INDEX_SCALES}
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
