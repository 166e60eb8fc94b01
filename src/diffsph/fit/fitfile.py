"""The fit result file (HDF5): written atomically after every iteration (so ``--resume`` continues a
killed fit) and read back by ``--resume`` and ``diffsph plot``."""
from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..base.atomic import atomic_h5
from ..base.errors import DiffsphError
from ..base.text import jsonable

__all__ = ["FIT_FORMAT", "FIT_FORMAT_VERSION", "fingerprint", "write_fit_file", "read_fit_file"]

FIT_FORMAT = "diffsph-fit"
FIT_FORMAT_VERSION = 1


def fingerprint(fc) -> str:
    """What a resumed fit must share with the saved one (parameters, bounds, mode, experiments, window)."""
    d = dict(names=list(fc.names), params=[(p.name, p.lo, p.hi, p.scale, p.shared) for p in fc.params],
             mode=fc.mode, experiments=[e.name for e in fc.experiments], window=list(fc.fit["window"]),
             burn_model=fc.fit["burn_model"])
    return json.dumps(d, sort_keys=True)


def write_fit_file(path, *, fc, prob, status, stage_reports, stage_results, running=(None, None), report=None,
                   uncertainty=None, header=None, start_curves=None, start_stage=None) -> None:
    """Write the fit result file (HDF5, atomically).  Layout::

        /            attrs: format="diffsph-fit", format_version, diffsph_version, created, status, mode,
                            fingerprint, config_toml (the fit config text), report (JSON, when finished)
        /result      names, theta, stderr, correlation (when finished)
        /stages/<s>  attrs: report (JSON), done; checkpoint: z, iterations, history, eval_history,
                     n_residual, n_jacobian, n_gradient, forward_evals, method, state__* (LM damping)
        /experiments/<name>  time_s (data clock), intensity, [sigma], model (fitted curve, data units, when
                     finished), start_model (the model at the start values, scale and baseline fitted,
                     in the first stage's fidelity: attr start_stage); attrs: scene, curve,
                     t_reflection_s, t_start_s
        every dataset: attrs units, long_name
    """
    stage_now, info = running

    def fill(f):
        f.attrs["format"] = FIT_FORMAT
        f.attrs["format_version"] = FIT_FORMAT_VERSION
        f.attrs["diffsph_version"] = __version__
        f.attrs["created"] = (header or {}).get("created", "")
        f.attrs["status"] = status
        f.attrs["mode"] = fc.mode
        f.attrs["fingerprint"] = fingerprint(fc)
        f.attrs["config_toml"] = fc.text
        f.attrs["config_json"] = json.dumps(jsonable(fc.to_dict()))
        if report is not None:
            f.attrs["report"] = json.dumps(jsonable(report))
        st = f.create_group("stages")
        for name, rep in stage_reports.items():
            g = st.create_group(name)
            g.attrs["report"] = json.dumps(jsonable(rep))
            g.attrs["done"] = bool(rep.get("done", False))
            _put_checkpoint(g.create_group("checkpoint"), stage_results[name])
        if stage_now is not None and info is not None and stage_now not in stage_reports:
            g = st.create_group(stage_now)
            g.attrs["report"] = json.dumps({"wall_s": 0.0})
            g.attrs["done"] = False
            c = g.create_group("checkpoint")
            c["z"] = np.asarray(info.z, float)
            c["iterations"] = int(info.iteration)
            c["forward_evals"] = int(info.forward_evals)
            c["method"] = str(info.method)
            if "lambda" in info.extra:
                c["state__lambda"] = float(info.extra["lambda"])
        if uncertainty is not None or report is not None:
            r = f.create_group("result")
            names = list(prob.space.names)
            r["names"] = np.asarray(names, dtype="S")
            final = stage_results[list(stage_results)[-1]]
            r["theta"] = np.asarray(final.theta, float)
            if uncertainty is not None:
                r["stderr"] = np.asarray(uncertainty.stderr, float)
                r["correlation"] = np.asarray(uncertainty.corr, float)
                r["cov"] = np.asarray(uncertainty.cov, float)
        ex = f.create_group("experiments")
        final = stage_results[list(stage_results)[-1]] if stage_results else None
        for k, e in enumerate(prob.experiments):
            g = ex.create_group(e.name)
            g.attrs["scene"] = e.cfg["scene"]["name"]
            g.attrs["curve"] = e.curve.source
            _ds(g, "time_s", e.curve.t, "s", "time on the data clock")
            _ds(g, "intensity", e.curve.y, "1", "measured intensity (camera units)")
            if e.curve.sigma is not None:
                _ds(g, "sigma", e.curve.sigma, "1", "standard deviation of the measured intensity")
            if getattr(prob, "model_sigma", None) is not None:
                _ds(g, "sigma_model", prob.model_sigma[k], "1",
                    "the model's resolution error added to sigma in quadrature (diffsph.fit.model_error)")
            if e.history is not None:
                g.attrs["t_reflection_s"] = float(e.history.t_reflection)
                g.attrs["t_start_s"] = float(e.t0)
            if final is not None and final.aux is not None and "curves" in final.aux:
                _ds(g, "model", np.asarray(final.aux["curves"][k], float), "1", "fitted model intensity")
            if start_curves is not None:
                _ds(g, "start_model", start_curves[k], "1", "model intensity at the start values")
                g.attrs["start_stage"] = str(start_stage)

    try:
        atomic_h5(path, fill)
    except OSError as e:
        raise DiffsphError(f"cannot write {path}: {e.strerror or e}") from None


def _ds(g, name, data, units, long_name):
    d = g.create_dataset(name, data=np.asarray(data))
    d.attrs["units"] = units
    d.attrs["long_name"] = long_name
    return d


def _put_checkpoint(g, res) -> None:
    g["z"] = np.asarray(res.z, float)
    g["iterations"] = int(res.iterations)
    g["history"] = np.asarray(res.history, float)
    g["eval_history"] = np.asarray(res.eval_history, np.int64)
    for k in ("n_residual", "n_jacobian", "n_gradient", "forward_evals"):
        g[k] = int(getattr(res, k))
    g["method"] = res.method
    for k, v in (res.state or {}).items():
        g[f"state__{k}"] = np.asarray(v, float)


def read_fit_file(path) -> dict:
    """Read a fit result file: ``{status, mode, fingerprint, report, stages: {name: {done, report,
    checkpoint}}, experiments: {...}}``; :class:`DiffsphError` if it is not one."""
    p = Path(path)
    if not p.is_file():
        raise DiffsphError(f"{path}: no such file")
    try:
        f = h5py.File(p, "r")
    except OSError as e:
        raise DiffsphError(f"{path}: not an HDF5 file ({e})") from None
    try:
        with f:
            if f.attrs.get("format") != FIT_FORMAT:
                raise DiffsphError(f"{path}: not a diffsph fit file (format {f.attrs.get('format')!r})")
            out = dict(format=FIT_FORMAT, status=str(f.attrs["status"]), mode=str(f.attrs["mode"]), fingerprint=str(f.attrs["fingerprint"]),
                       config_toml=str(f.attrs["config_toml"]),
                       config=json.loads(f.attrs["config_json"]) if "config_json" in f.attrs else None,
                       report=json.loads(f.attrs["report"]) if "report" in f.attrs else None, stages={}, experiments={})
            for name, g in f.get("stages", {}).items():
                c = g["checkpoint"]
                ck = {}
                for k, v in c.items():
                    a = v[()]
                    if k.startswith("state__"):
                        ck.setdefault("state", {})[k[len("state__"):]] = float(a) if np.ndim(a) == 0 else np.asarray(a)
                    elif isinstance(a, bytes):
                        ck[k] = a.decode()
                    elif np.ndim(a) == 0:
                        ck[k] = a.item()
                    else:
                        ck[k] = np.asarray(a)
                ck.setdefault("state", {})
                out["stages"][name] = dict(done=bool(g.attrs["done"]), report=json.loads(g.attrs["report"]), checkpoint=ck)
            for name, g in f.get("experiments", {}).items():
                out["experiments"][name] = {k: np.asarray(v) for k, v in g.items()} | {
                    k: (v.decode() if isinstance(v, bytes) else v) for k, v in g.attrs.items()}
            if "result" in f:
                out["result"] = {k: np.asarray(v) for k, v in f["result"].items()}
    except DiffsphError:
        raise
    except (KeyError, ValueError, TypeError, OSError, json.JSONDecodeError) as e:
        raise DiffsphError(f"{path}: malformed diffsph fit file ({type(e).__name__}: {e})") from None
    return out
