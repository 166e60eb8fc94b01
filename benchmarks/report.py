"""Turn the benchmark JSON files into ``RESULTS.md`` and PNG plots (called by ``run.py``).

Every table row carries an HTML anchor (``<a id="..."></a>``) so the README and the docs can link
to ``benchmarks/RESULTS.md#<id>``. Nothing here measures anything; numbers come from the JSON only.
"""
from __future__ import annotations

import glob
import json
import math
import os

BUDGETS_S = (0.01, 0.1, 1.0, 10.0, 100.0)


# ---------------------------------------------------------------------------------------------
def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def f3(v, spec=".3g"):
    if v is None:
        return "—"
    if isinstance(v, str):
        return v
    if not num(v):
        return str(v)
    return format(v, spec)


def pct(v):
    return "—" if not num(v) else f"{100 * v:.3g} %"


def anchor(i):
    return f'<a id="{i}"></a>`{i}`'


def table(head, rows):
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def provenance(d, current):
    """A line under a section whose JSON was written by an earlier invocation."""
    if d is None or current:
        return ""
    return (f"\n> **From an earlier invocation**, not this one: `{d.get('command', '?')}` at {d.get('date', '?')} "
            f"(load average before {d.get('loadavg_before')}).\n")


# ---------------------------------------------------------------------------------------------
# plots
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_pareto(path, series, xlabel, ylabel, title):
    """series: list of (label, [(x, y)], style dict)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 5.0), dpi=110)
    any_pts = False
    for label, pts, style in series:
        pts = [(x, y) for x, y in pts if num(x) and num(y) and x > 0 and y > 0]
        if not pts:
            continue
        pts.sort()
        any_pts = True
        ax.plot([p[0] for p in pts], [p[1] for p in pts], label=label, **style)
    if any_pts:
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    if any_pts:
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


OURS_STYLE = {"gsph": dict(color="k", marker="o", lw=2), "av": dict(color="0.45", marker="s", lw=2)}
PEER_MARKERS = "v^<>dph*XP"


def _peer_style(i, peer):
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return dict(color=cmap(i % 10), marker=PEER_MARKERS[i % len(PEER_MARKERS)], lw=1,
                ls="--" if peer == "clawpack" else "-", ms=5)


# ---------------------------------------------------------------------------------------------
def peer_label(r):
    s = r.get("setup_label") or r.get("setup") or ""
    return f"{r['peer']} {r['scheme']}" + (f" ({s})" if s else "")


def peer_id(r):
    s = (r.get("setup_label") or "").replace(":", "-").replace("_", "-")
    return f"peer-{r['peer']}-{r['problem']}-{r['scheme']}-n{r['resolution']}" + (f"-{s}" if s else "")


def section_pareto(P, peers, resdir, current, current_peers):
    md = ["## 1. Error against wall time (Pareto)", ""]
    if P is None:
        return md + ["Not run (no `pareto.json`).", ""]
    md.append(provenance(P, current))
    md.append(f"diffsph rows: a warm-up `api.run` (compile + run), then the median of up to {P.get('repeats')} "
              "compile-free repeats (`n rep`; runs longer than 30 s are repeated once). "
              "`wall s` excludes compilation, `compile s` is the warm-up minus the median. Error definitions "
              "are in `bench_pareto.py`'s docstring (also in `results/pareto.json`).")
    if peers is not None:
        md.append("")
        md.append("Peer rows (PySPH, Clawpack/PyClaw) come from `benchmarks/peers/run_peers.py`, run by the same "
                  "`run.py` invocation" + ("" if current_peers else " (**not** this one, see below)") +
                  "; each peer configuration runs once in its own subprocess; `wall s` is the peer's time stepping "
                  "only (PySPH `Solver.solve()`, PyClaw `Controller.run()`), its set-up/code generation is in "
                  "`compile s`. The peers' L1 is the same spacing-weighted domain mean as ours.")
    md.append("")
    rows = P.get("rows", [])
    prs = [r for r in (peers or {}).get("results", [])]
    for prob, errkey, errname in (("sod", "l1_density", "density L1"), ("strong", "l1_density", "density L1 [kg/m³]")):
        ours = [r for r in rows if r["problem"] == prob]
        theirs = [r for r in prs if r.get("problem") == prob]
        if not ours and not theirs:
            continue
        md += [f"### {prob}: {errname} against the exact solution", ""]
        trows = []
        for r in ours:
            trows.append([anchor(r["id"]), "diffsph", r["scheme"], r["particles"], r["steps"], f3(r.get("wall_s")),
                          r.get("repeats"), f3(r.get("compile_s")), f3(r.get(errkey)), pct(r.get("T2_err")), pct(r.get("blip")),
                          "ok" if r["finite"] else ("expected failure (av stencil limit): " if r.get("expected_failure")
                                                    else "failed: ") + str(r.get("error_text"))])
        for r in theirs:
            ok = str(r.get("status", "")).startswith("ok")
            trows.append([anchor(peer_id(r)), r["peer"] + " " + str(r.get("peer_version", "")), peer_label(r).split(" ", 1)[1],
                          r.get("n_particles", r.get("resolution")), r.get("n_steps", "—"), f3(r.get("wall_s")), 1,
                          f3(r.get("setup_s")), f3(r.get("L1_rho")), pct(r.get("T2_err")), pct(r.get("blip")),
                          "ok" if ok else str(r.get("status"))[:300]])
        md.append(table(["id", "code", "scheme", "particles / cells", "steps", "wall s", "n rep", "compile s", errname,
                         "T2 error", "contact p blip", "status"], trows))
        md += ["", "`T2 error`: median temperature between contact and shock against the exact one; `contact p blip`: "
                   "max |p − p*|/p* within half the distance from the contact to the nearer wave — the same "
                   "definitions for every code (`run_peers.py: analyse`)."]
        png = f"pareto_{prob}.png"
        series = []
        for sch in ("gsph", "av"):
            pts = [(r.get("wall_s"), r.get(errkey)) for r in ours if r["scheme"] == sch and r["finite"]]
            series.append((f"diffsph {sch}", pts, OURS_STYLE[sch]))
        labels = sorted({peer_label(r) for r in theirs})
        for i, lab in enumerate(labels):
            pts = [(r.get("wall_s"), r.get("L1_rho")) for r in theirs if peer_label(r) == lab]
            series.append((lab, pts, _peer_style(i, lab.split()[0])))
        plot_pareto(os.path.join(resdir, png), series, "wall time [s] (compile / set-up excluded)", errname,
                    f"{prob}: error against wall time")
        md += ["", f"![{prob} Pareto](results/{png})", ""]

    ex = [r for r in rows if r["problem"] == "exp6"]
    if ex:
        md += ["### exp6: measured shock Mach number, p5 and T5 against ideal shock-tube theory", ""]
        i0 = next((r for r in ex if r["finite"]), {})
        md.append(f"Ideal: M = {f3(i0.get('shock_mach_ideal'), '.5g')}, p5 = {f3(i0.get('p5_Pa_ideal'), '.5g')} Pa, "
                  f"T5 = {f3(i0.get('T5_K_ideal'), '.5g')} K (gas only, t_end = 8 ms).")
        md.append("")
        trows = [[anchor(r["id"]), f3(r["resolution"]), r["particles"], r["steps"], f3(r.get("wall_s")), r.get("repeats"),
                  f3(r.get("compile_s")), f3(r.get("shock_mach"), ".5g"), pct(r.get("shock_mach_rel_err")),
                  f3(r.get("p5_Pa"), ".5g"), pct(r.get("p5_Pa_rel_err")), f3(r.get("T5_K"), ".5g"),
                  pct(r.get("T5_K_rel_err")), pct(r.get("err_max"))] for r in ex]
        md.append(table(["id", "dx m", "particles", "steps", "wall s", "n rep", "compile s", "Mach", "err", "p5 Pa", "err",
                         "T5 K", "err", "max err"], trows))
        series = [(f"{k} rel. error", [(r.get("wall_s"), r.get(f"{k}_rel_err")) for r in ex if r["finite"]],
                   dict(marker=m, lw=1.5)) for k, m in (("shock_mach", "o"), ("p5_Pa", "s"), ("T5_K", "^"))]
        plot_pareto(os.path.join(resdir, "pareto_exp6.png"), series, "wall time [s]", "relative error vs ideal theory",
                    "exp6 (gas only): error against wall time")
        md += ["", "![exp6 Pareto](results/pareto_exp6.png)", ""]

    ei = [r for r in rows if r["problem"] == "exp6_inert"]
    if ei:
        ref = next((r for r in ei if r.get("reference")), None)
        md += ["### exp6_inert: maximum particle temperature history against a converged run", ""]
        if ref is not None:
            md.append(f"Reference: dx = {f3(ref['resolution'])} m ({ref['particles']} gas + {ref['cloud_particles']} "
                      f"cloud particles, {ref['steps']} steps, {f3(ref.get('wall_s'))} s, one run), "
                      f"peak max T_d = {f3(ref.get('max_Td_peak_K'), '.5g')} K. Error = mean over the records "
                      "t ∈ [0, t_end] of |max_Td − max_Td_ref| (`err_rel`: divided by the reference's rise).")
            md.append("")
        trows = [[anchor(r["id"]), f3(r["resolution"]), r["particles"], r["cloud_particles"], r["steps"], f3(r.get("wall_s")),
                  r.get("repeats"), f3(r.get("compile_s")), f3(r.get("err_mean_K")), f3(r.get("err_max_K")),
                  pct(r.get("err_rel")), "reference" if r.get("reference") else ("ok" if r["finite"] else
                                                                                  f"failed: {r.get('error_text')}")]
                 for r in ei]
        md.append(table(["id", "dx m", "gas", "cloud", "steps", "wall s", "n rep", "compile s", "mean abs err K",
                         "max abs err K", "rel", "status"], trows))
        series = [("mean |ΔT| [K]", [(r.get("wall_s"), r.get("err_mean_K")) for r in ei if not r.get("reference")],
                   dict(marker="o", color="k", lw=2))]
        plot_pareto(os.path.join(resdir, "pareto_exp6_inert.png"), series, "wall time [s]",
                    "mean |max_Td - max_Td_ref| [K]", "exp6_inert: particle-temperature history error against wall time")
        _plot_histories(os.path.join(resdir, "exp6_inert_maxTd.png"), ei)
        md += ["", "![exp6_inert Pareto](results/pareto_exp6_inert.png) ![histories](results/exp6_inert_maxTd.png)", ""]
    return md


def _plot_histories(path, rows):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.2), dpi=110)
    for r in rows:
        h = r.get("max_Td_history")
        if not h:
            continue
        lab = f"dx = {r['resolution']:g} m" + (" (reference)" if r.get("reference") else "")
        ax.plot([1e3 * t for t in h["t_s"]], h["max_Td_K"], lw=2 if r.get("reference") else 1, label=lab)
    ax.set_xlabel("t [ms]")
    ax.set_ylabel("max particle temperature [K]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------
def section_peers(P, peers, current_peers, peers_run):
    md = ["## 2. Peers side by side", ""]
    if peers is None:
        why = (peers_run or {}).get("failure") or "not run"
        return md + [f"Peer results missing: {why}", ""]
    md.append(provenance(peers, current_peers))
    v = peers.get("versions", {})
    md.append("Peer versions: " + ", ".join(f"{k} {v[k]}" for k in v) + ". Peer command: `" + str(peers.get("command")) +
              "`.")
    md.append("")
    res = peers.get("results", [])
    bad = [r for r in res if not str(r.get("status", "")).startswith("ok")]
    if bad:
        md += ["Peer runs that failed (exact failure text):", ""]
        md.append(table(["id", "peer", "problem", "scheme", "n", "failure"],
                        [[anchor(peer_id(r)), r["peer"], r["problem"], r["scheme"], r["resolution"],
                          str(r.get("status")).replace("|", "\\|")[:400]] for r in bad]))
        md.append("")
    for k, val in v.items():
        if str(val).startswith("not installed"):
            md.append(f"- `{k}`: {val}")
    ours = [r for r in (P or {}).get("rows", []) if r["problem"] in ("sod", "strong") and r["finite"]]
    md += ["### Matched resolution", "",
           "Same problem, same number of particles (PySPH: total fluid particles; PyClaw: cells). "
           "`err ratio` = peer L1 / diffsph gsph L1 (> 1: diffsph more accurate); `time ratio` = peer wall / "
           "diffsph gsph wall (> 1: diffsph faster).", ""]
    trows = []
    for prob in ("sod", "strong"):
        for r in [x for x in res if x.get("problem") == prob and str(x.get("status", "")).startswith("ok")]:
            n = r.get("n_particles", r.get("resolution"))
            o = next((x for x in ours if x["problem"] == prob and x["scheme"] == "gsph" and x["particles"] == n), None)
            if o is None:
                continue
            er = r.get("L1_rho") / o["l1_density"] if num(r.get("L1_rho")) and num(o.get("l1_density")) else None
            tr = r.get("wall_s") / o["wall_s"] if num(r.get("wall_s")) and num(o.get("wall_s")) else None
            trows.append([anchor("match-" + peer_id(r)[5:]), prob, n, peer_label(r), f3(r.get("L1_rho")),
                          f3(r.get("wall_s")), f"[{f3(o['l1_density'])}](#{o['id']})", f3(o["wall_s"]), f3(er), f3(tr)])
    md.append(table(["id", "problem", "n", "peer", "peer L1", "peer wall s", "diffsph gsph L1", "diffsph wall s",
                     "err ratio", "time ratio"], trows) if trows else "No matched resolutions in this run.")
    md.append("")
    # verdict against SPH peers
    for prob in ("sod", "strong"):
        pairs = [(r, next((x for x in ours if x["problem"] == prob and x["scheme"] == "gsph"
                           and x["particles"] == r.get("n_particles", r.get("resolution"))), None))
                 for r in res if r.get("problem") == prob and r["peer"] == "pysph"
                 and str(r.get("status", "")).startswith("ok")]
        pairs = [(r, o) for r, o in pairs if o is not None and num(r.get("L1_rho")) and num(r.get("wall_s"))]
        if pairs:
            acc = sum(1 for r, o in pairs if o["l1_density"] < r["L1_rho"])
            fast = sum(1 for r, o in pairs if o["wall_s"] < r["wall_s"])
            both = sum(1 for r, o in pairs if o["l1_density"] < r["L1_rho"] and o["wall_s"] < r["wall_s"])
            md.append(f"- **{prob}, against PySPH at matched resolution**: diffsph gsph is more accurate in {acc} of "
                      f"{len(pairs)} pairings, faster in {fast} of {len(pairs)}, both in {both} of {len(pairs)}.")
        cl = [(r, next((x for x in ours if x["problem"] == prob and x["scheme"] == "gsph"
                        and x["particles"] == r.get("resolution")), None))
              for r in res if r.get("problem") == prob and r["peer"] == "clawpack" and str(r.get("status", "")).startswith("ok")]
        cl = [(r, o) for r, o in cl if o is not None and num(r.get("L1_rho"))]
        for r, o in cl:
            md.append(f"- **{prob}, against PyClaw {r['scheme']} at n = {r['resolution']}**: PyClaw's L1 is "
                      f"{f3(r['L1_rho'] / o['l1_density'])}× ours, its wall time {f3(r['wall_s'] / o['wall_s'])}× ours.")
    md.append("")
    md += ["### Error reached within a fixed time budget", "",
           "Smallest error among each code/scheme's runs whose wall time (compile/set-up excluded) fits the budget; "
           "— = no run that fast was measured.", ""]
    for prob in ("sod", "strong"):
        series = {}
        for r in ours:
            if r["problem"] == prob:
                series.setdefault(f"diffsph {r['scheme']}", []).append((r.get("wall_s"), r.get("l1_density"), r["id"]))
        for r in res:
            if r.get("problem") == prob and str(r.get("status", "")).startswith("ok"):
                series.setdefault(peer_label(r), []).append((r.get("wall_s"), r.get("L1_rho"), peer_id(r)))
        if not series:
            continue
        trows = []
        for lab, pts in sorted(series.items(), key=lambda kv: (not kv[0].startswith("diffsph"), kv[0])):
            cells = []
            for b in BUDGETS_S:
                ok = [(e, i) for w, e, i in pts if num(w) and num(e) and w <= b]
                cells.append(f"[{f3(min(ok)[0])}](#{min(ok)[1]})" if ok else "—")
            trows.append([anchor(f"budget-{prob}-" + lab.replace(" ", "-").replace("(", "").replace(")", "")
                                 .replace(":", "-").replace("_", "-")), lab] + cells)
        md += [f"**{prob}**", "", table(["id", "code / scheme"] + [f"≤ {b:g} s" for b in BUDGETS_S], trows), ""]
    return md


# ---------------------------------------------------------------------------------------------
def section_scaling(S, resdir, current, gas):
    md = ["## 3. Cost scaling", ""]
    if S is None:
        return md + ["Not run (no `scaling.json`).", ""]
    md.append(provenance(S, current))
    md.append(f"Median of {S.get('repeats')} timed calls after a warm-up; compile = first call − median. "
              "Definitions in `bench_scaling.py`.")
    md.append("")
    n = S.get("n", [])
    if n:
        md += ["### Time per particle-step against particle count (sod, fixed step count)", ""]
        md.append(table(["id", "scheme", "dtype", "N", "steps", "stencil K", "run s", "ns / particle-step", "compile s",
                         "flags"],
                        [[anchor(r["id"]), r["scheme"], r["dtype"], r["N"], r["steps"], r.get("stencil"), f3(r["run_s"]),
                          f3(r["ns_per_particle_step"]), f3(r.get("compile_s")),
                          "ok" if r.get("finite") else f"err_code {r.get('err_code')}"] for r in n]))
        plt = _plt()
        fig, ax = plt.subplots(figsize=(6.5, 4.2), dpi=110)
        for sch in sorted({r["scheme"] for r in n}):
            for dt, ls in (("float64", "-"), ("float32", "--")):
                pts = sorted((r["N"], r["ns_per_particle_step"]) for r in n if r["scheme"] == sch and r["dtype"] == dt)
                if pts:
                    ax.plot(*zip(*pts), ls=ls, marker="o", label=f"{sch} {dt}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("particles N")
        ax.set_ylabel("ns per particle-step")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(resdir, "scaling_n.png"))
        plt.close(fig)
        md += ["", "![scaling](results/scaling_n.png)", ""]
    ph = S.get("physics", [])
    if ph:
        md += ["### Gas only against gas + particles (+ burn), equal gas resolution", ""]
        md.append(table(["id", "variant", "scene", "gas", "cloud", "steps", "run s", "µs / step", "ns / gas-particle-step",
                         "× gas only", "compile s"],
                        [[anchor(r["id"]), r["variant"], r["scene"] + (" " + " ".join(r["overrides"]) if r["overrides"] else ""),
                          r["gas_particles"], r["cloud_particles"], r["steps"], f3(r["run_s"]), f3(r["us_per_step"]),
                          f3(r["ns_per_gas_particle_step"]), f3(r.get("ratio_to_gas")), f3(r.get("compile_s"))]
                         for r in ph]))
        md.append("")
    ad = S.get("ad", [])
    if ad:
        md += ["### Derivative cost and peak memory against run length", "",
               "Each row is a fresh subprocess (scene and modes in `bench_scaling.py`). `× primal` = run time / the "
               "primal's at the same length. Memory: `peak RSS` = `ru_maxrss` of the whole process at its end (set-up, "
               "compile and run; compile dominates it); `warm-call RSS growth` = the high-water mark during the timed "
               "calls minus the resident size before them (the mark is reset through `/proc/self/clear_refs` and read "
               "as `VmHWM`); `XLA temp` = the compiled program's scratch buffers (`memory_analysis().temp_size_in_bytes`), "
               "the figure that grows with run length when reverse mode stores residuals. `compile s` = ahead-of-time "
               "`lower().compile()`.", ""]
        md.append(table(["id", "mode", "steps", "chunk", "run s", "× primal", "compile s", "XLA temp MiB",
                         "warm-call RSS growth MiB", "peak RSS MiB", "status"],
                        [[anchor(r["id"]), r["mode"], r["steps"], r.get("chunk") or "—", f3(r.get("run_s")),
                          f3(r.get("ratio_to_primal")), f3(r.get("compile_s")), f3(r.get("xla_temp_MiB"), ".4g"),
                          f3(r.get("exec_growth_MiB"), ".4g"), f3(r.get("peak_rss_MiB"), ".4g"),
                          "ok" if r.get("finite") else r.get("failure", "non-finite")] for r in ad]))
        plt = _plt()
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4), dpi=110)
        for mode in [m for m in ("primal", "rev-none", "rev-step", "rev-chunk", "fwd") if any(r["mode"] == m for r in ad)]:
            pts = sorted((r["steps"], r.get("xla_temp_MiB"), r.get("ratio_to_primal")) for r in ad
                         if r["mode"] == mode and num(r.get("xla_temp_MiB")) and num(r.get("ratio_to_primal")))
            if pts:
                a1.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=mode)
                if mode != "primal":
                    a2.plot([p[0] for p in pts], [p[2] for p in pts], marker="o", label=mode)
        a1.set_xlabel("steps")
        a1.set_ylabel("XLA temp buffers [MiB]")
        a1.set_yscale("symlog", linthresh=1.0)
        a1.set_xscale("log")
        a2.set_xlabel("steps")
        a2.set_ylabel("derivative time / primal time")
        a2.set_xscale("log")
        for a in (a1, a2):
            a.grid(alpha=0.3)
            a.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(resdir, "ad_cost_memory.png"))
        plt.close(fig)
        md += ["", "![AD cost and memory](results/ad_cost_memory.png)", ""]
    md.append(_external_gas(gas))
    return md


def _external_gas(gas):
    if not gas:
        return ("The gas-solver benchmark (`benchmarks/gas_bench.py`, another engineer's) did not produce a result "
                "in this run.\n")
    lines = []
    for name, d, cur in gas:
        lines.append(f"- `{name}` ({'this run' if cur else 'an earlier run: ' + str(d.get('command')) + ' at ' + str(d.get('date'))}): "
                     f"written by `benchmarks/gas_bench.py`; its own Markdown is "
                     f"[{name[:-5]}.md](results/{name[:-5]}.md) where present.")
    return "Gas-solver benchmark (error–time, ns per particle-step by scheme and stencil, exp6 wall time):\n\n" + \
        "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
def section_grid(G, current):
    md = ["## 4. Grids across devices", ""]
    if G is None:
        return md + ["Not run (no `grid_devices.json`).", ""]
    md.append(provenance(G, current))
    md.append("Fresh subprocesses with `XLA_FLAGS=--xla_force_host_platform_device_count=1` and `=2`; batches sharded "
              "over a 1-D `jax.sharding.Mesh` (`NamedSharding`, `PartitionSpec(\"batch\")`). `cpu/wall` = process "
              "CPU time over wall time of the timed calls (≈ 2 would be a full 2-core split; ≈ 1 or less means the "
              "shared machine gave the process at most one core). `cores`: all the machine's cores (XLA's default: each "
              "device runs its large element-wise ops on a pool over all cores, so one device may already use both) or "
              "the process pinned to as many cores as devices (`os.sched_setaffinity`: the device count is then the only "
              "parallelism, the scaling of the sharding itself). Definitions in `bench_grid_devices.py`.")
    md.append("")
    rows = G.get("rows", [])
    md.append(table(["id", "grid", "cores", "devices", "points / call", "throughput eval/s", "compile s", "cpu/wall",
                     "load avg", "status"],
                    [[anchor(r["id"]), r["source"], (f"all ({r.get('cores', '?')})" if r.get("threads", "default") == "default" else f"pinned to {r.get('cores', '?')}"),
                      r.get("devices", r["requested_devices"]), r.get("points", r.get("batch")),
                      f3(r.get("evals_per_s"), ".4g"), f3(r.get("compile_s")), f3(r.get("cpu_per_wall")),
                      r.get("loadavg_before"), "ok" if r.get("finite") else r.get("failure", "non-finite")] for r in rows]))
    md.append("")
    for src, sp in (G.get("speedup") or {}).items():
        md.append(f"- {anchor(sp['id'])} **{src}: 2 devices / 1 device = {sp['ratio_2_over_1']:.2f}×** "
                  f"(target ≥ {sp['target']}×: {'met' if sp['meets_target'] else '**not met**'}).")
    md.append("")
    return md


# ---------------------------------------------------------------------------------------------
def _fit_rows(d):
    """Pareto rows (id, twin, stage, wall, params, rel errors) from the fitting issue's fit_acceptance.json."""
    rows = []
    for key, e in sorted(d.items()):
        if not (key.startswith("twin_") or key == "joint") or not isinstance(e, dict) or "report" not in e:
            continue
        rep = e["report"]
        names = rep.get("names") or list(rep.get("params", {}))
        truth = {n: e[n]["true"] for n in names if isinstance(e.get(n), dict) and "true" in e[n]}
        stages = rep.get("stages", {})
        inert = sum(float(x.get("inert_wall_s") or 0.0) for x in rep.get("experiments", {}).values())
        cached = all(x.get("inert_cached") for x in rep.get("experiments", {}).values())
        cands = []
        if rep.get("mode") == "frozen+coupled" and "frozen" in stages:
            cands.append(("frozen", stages["frozen"].get("wall_s"), stages["frozen"].get("params", {}), stages["frozen"]))
            # stage walls (optimisation only: no inert run, no profile-likelihood intervals)
            polish = (stages["frozen"].get("wall_s") or 0.0) + (stages.get("coupled", {}).get("wall_s") or 0.0)
            cands.append(("frozen+coupled polish", polish, rep.get("params", {}), rep))
        elif rep.get("mode") in ("frozen", "coupled"):
            st = stages.get(rep["mode"], {})
            cands.append((rep["mode"], st.get("wall_s", rep.get("wall_s")), rep.get("params", {}), rep))
        for stage, wall, params, src in cands:
            err = {n: abs(params[n] - truth[n]) / abs(truth[n]) for n in names if n in params and n in truth and truth[n]}
            rows.append(dict(id=f"fit-{key.replace('_', '-')}-{stage.split()[0].replace('+', '-')}", twin=key, stage=stage,
                             wall_s=wall, params=params, truth=truth, rel_err=err,
                             max_rel_err=max(err.values()) if err else None, forward_evals=src.get("forward_evals"),
                             iterations=src.get("iterations"), reason=src.get("reason"), inert_s=inert,
                             inert_cached=cached, mode=rep.get("mode"), measured=(e.get("measured") or {}).get("date")))
    return rows


def section_fit(resdir, repo_results, fit_costs):
    md = ["## 5. Fitting: recovered-parameter error against wall time", ""]
    files = sorted(set(glob.glob(os.path.join(resdir, "fit_*.json")) + glob.glob(os.path.join(repo_results, "fit_*.json"))),
                   key=lambda f: (os.path.basename(f), f))
    seen, par = set(), []
    for f in files:  # one per name, the output folder first
        if os.path.basename(f) not in seen and os.path.basename(f) != "fit_costs.json":
            seen.add(os.path.basename(f))
            par.append(f)
    acc = [f for f in par if os.path.basename(f) == "fit_acceptance.json"]
    rows = []
    if acc:
        d = load(acc[0]) or {}
        md.append(f"From the fitting issue's `{os.path.basename(acc[0])}`, written by **`{d.get('command', '?')}`** at "
                  f"{d.get('date', '?')} (load average before {d.get('loadavg_before')}), **not** by this command: "
                  "`run.py` reads it as it is (twin-data fits take minutes each). Twin data: synthetic curves "
                  "made by the model itself from known parameters (`fitting/data/*_synthetic.json`). Error = "
                  "|fitted − true| / true per parameter; wall = optimisation time (the frozen stage's, the frozen "
                  "plus the coupled stage's for frozen + coupled polish; no inert run, no profile-likelihood "
                  "intervals). `inert s` = the inert history's run time (0 when read from the disk cache). "
                  "The file's parts come from several invocations: `measured` gives each one's date.")
        md.append("")
        rows = _fit_rows(d)
        if rows:
            md.append(table(["id", "twin", "stage", "wall s", "inert s", "iterations", "forward evals", "stop",
                             "fitted", "true", "max rel err", "measured"],
                            [[anchor(r["id"]), r["twin"], r["stage"], f3(r["wall_s"]), f3(r["inert_s"]),
                              r["iterations"], r["forward_evals"], r["reason"],
                              ", ".join(f"{k} = {f3(v, '.4g')}" for k, v in r["params"].items()),
                              ", ".join(f"{k} = {f3(v, '.4g')}" for k, v in r["truth"].items()),
                              pct(r["max_rel_err"]), r.get("measured", "—")] for r in rows]))
            md.append("")
            modes = {r["mode"] for r in rows}
            if "coupled" not in modes:
                md.append("- **coupled-only fit: pending.** The fitting outputs hold no twin fit run in `coupled` mode "
                          "from the start point, so its error–time point is not reported.")
            series = {}
            for r in sorted(rows, key=lambda q: q["wall_s"] or 0.0):  # one curve per data set (twin_oh_coupled joins twin_oh)
                series.setdefault(r["twin"].replace("_coupled", ""), []).append((r["wall_s"], r["max_rel_err"]))
            plot_pareto(os.path.join(resdir, "pareto_fit.png"),
                        [(k, v, dict(marker="o", lw=1.5)) for k, v in series.items()], "fit wall time [s]",
                        "max relative parameter error", "twin-data fits: parameter error against wall time")
            md += ["", "![fit Pareto](results/pareto_fit.png)", ""]
        gr = d.get("gradients") or {}
        if gr.get("frozen") or gr.get("coupled"):
            md += ["Gradient of the fit loss by AD against central differences (exp6.toml at its start point, same file, "
                   "part `gradients`): relative difference at each relative FD step.", ""]
            first = next(v for v in (gr.get("frozen"), gr.get("coupled")) if v)
            steps = [r["rel_step"] for r in next(iter(first["fd"].values()))["rows"]]
            trs = []
            for mode in ("frozen", "coupled"):
                m = gr.get(mode) or {}
                for name, v in (m.get("fd") or {}).items():
                    trs.append([anchor(f"fit-grad-{mode}-{name.replace('_', '')}"), mode, name] +
                               [f3(r["rel_err"], ".1e") for r in v["rows"]] + [f3(v["best_rel_err"], ".1e")])
            md += [table(["id", "mode", "parameter"] + [f"step {x:g}" for x in steps] + ["best"], trs), ""]
        kv = (d.get("twin_kv") or {}).get("report", {}).get("profile")
        if kv:
            rep = d["twin_kv"]["report"]
            md += ["Gauss–Newton errors against profile-likelihood intervals (K&V twin, same file, `twin_kv`):", "",
                   table(["id", "parameter", "fitted", "true", "Gauss–Newton ± 1σ", "profile 1σ interval", "profile half-width / GN"],
                         [[anchor(f"fit-profile-kv-{n.replace('_', '')}"), n, f3(rep["params"][n], ".5g"),
                           f3(d["twin_kv"].get(n, {}).get("true"), ".5g"), f3(rep["stderr"][n], ".3g"),
                           f"[{f3(p['lower'], '.5g')}, {f3(p['upper'], '.5g')}]",
                           f3(p["half_width"] / rep["stderr"][n] if p.get("half_width") and rep["stderr"][n] else None)]
                          for n, p in kv.items()]), ""]
        nm = d.get("nm") or {}
        if nm:
            md += ["Gradient fit (LM with forward-mode Jacobians) against Nelder–Mead on the same frozen-mode loss "
                   "(same file):", ""]
            md.append(table(["id", "fit", "params", "LM evals (total)", "LM evals to reach", "LM wall s",
                             "NM evals to reach LM loss", "NM wall s to reach", "evals ratio",
                             "ratio, Jacobian at measured cost", "secant LM (broyden) evals to reach", "its ratio"],
                            [[anchor(f"fit-nm-{k}"), v.get("config"), v.get("p"), v.get("lm", {}).get("forward_evals"),
                              v.get("lm", {}).get("evals_to_reach"),
                              f3(v.get("lm", {}).get("wall_s")), v.get("nelder_mead", {}).get("evals_to_reach"),
                              f3(v.get("nelder_mead", {}).get("wall_s_to_reach")), f3(v.get("ratio_evals_to_reach")),
                              f3((v.get("measured_cost") or {}).get("ratio_evals_to_reach")),
                              (v.get("lm_broyden") or {}).get("evals_to_reach"),
                              f3((v.get("lm_broyden") or {}).get("ratio_evals_to_reach"))]
                             for k, v in nm.items() if isinstance(v, dict) and "lm" in v]))
            md.append("")
    ens = [(f, load(os.path.join(repo_results, f))) for f in sorted(os.listdir(repo_results))
           if f.startswith("twin_ensemble_") and f.endswith(".json")] if os.path.isdir(repo_results) else []
    ens = [(f, d) for f, d in ens if d and d.get("rows")]
    if ens:
        md += ["Twin ensembles (`benchmarks/twin_ensemble.py`: one noiseless truth, several camera records with "
               "the shipped corruption, each fitted; not re-run by this command):", "",
               table(["id", "file", "command", "date", "start", "records", "within 10 %", "relative errors"],
                     [[anchor(f"ensemble-{f[len('twin_ensemble_'):-5].replace('_', '-')}"), f"`{f}`", f"`{d.get('command')}`",
                       d.get("date"), d.get("start", "truth"), s["n"], f"{s['within_10pct']}/{s['n']}",
                       ", ".join(f"{100 * r['rel_err']:+.1f} %" if r.get("rel_err") is not None else "–"
                                 for r in d["rows"])] for f, d, s in ((f, d, _ens_summary(d)) for f, d in ens)]), ""]
    if not rows:
        md.append("**Pending.** The fitting engineer's outputs (`benchmarks/results/fit_*.json` with frozen / coupled / "
                  "frozen + coupled-polish twin-data fits) are missing or hold no twin fit, so no number is reported.")
        md.append("")
    for f in par:
        if f in acc:
            continue
        d = load(f) or {}
        md.append(f"- also present: `{os.path.basename(f)}` ({d.get('command', '?')}, {d.get('date', '?')}).")
    if fit_costs:
        name, d, cur = fit_costs
        md.append(f"- coupled-mode derivative/forward ratios, peak memory and grid/batch throughput from the fitting issue's "
                  f"`benchmarks/fit_bench.py`: `results/{name}` ({'run by this command' if cur else 'an earlier run at ' + str(d.get('date'))}"
                  f"{', command `' + str(d.get('command')) + '`' if not cur else ''})"
                  + (f"; its parts {', '.join(d['kept_from_earlier_run'])} were kept from the run before that one "
                     "(same script, not re-measured)." if d.get("kept_from_earlier_run") else "."))
        md += _fit_costs_table(d)
    md.append("")
    return md


def _fit_costs_table(d):
    """A compact view of fit_costs.json's derivative rows, whatever their exact layout."""
    rows = []
    der = d.get("derivs")
    items = der if isinstance(der, list) else (list(der.values()) if isinstance(der, dict) else [])
    flat = []
    for it in items:
        if isinstance(it, dict) and ("kind" in it or "ratio" in it):
            flat.append(it)
        elif isinstance(it, list):
            flat += [x for x in it if isinstance(x, dict)]
        elif isinstance(it, dict):
            flat += [x for x in it.values() if isinstance(x, dict) and ("kind" in x or "ratio" in x)]
    for r in flat:
        rows.append([anchor(f"fitcost-{r.get('kind', '?')}-dx{r.get('dx', '?')}".replace(".", "p")), r.get("kind"),
                     r.get("dx"), r.get("steps", "—"), f3(r.get("run_s", r.get("time_s"))),
                     f3(r.get("ratio_to_forward", r.get("ratio"))), f3(r.get("peak_rss_MiB"), ".4g"),
                     f3(r.get("xla_temp_MiB"), ".4g"), r.get("status", "ok")])
    out = []
    if rows:
        out += ["", "Derivatives of the coupled residual (exp6, O&H {c2, T_ign}, the burn window from the stored inert "
                "state; definitions in `fit_bench.py`'s docstring): `jvp` / `jacfwd` = the whole (m × 2) Jacobian by "
                "forward mode, `fd` = central differences in one vmapped batch (not a derivative through the "
                "simulation), `rev-*` = the gradient of the loss by reverse mode (`step`: one stored state per step, "
                "`two_level`: checkpoints per record and per step). Peak RSS = the process's high-water mark.", "",
                table(["id", "kind", "dx m", "steps", "time s", "× forward", "peak RSS MiB", "XLA temp MiB", "status"], rows), ""]
    g = d.get("grid") or {}
    if g.get("points"):
        out += [f"{anchor('fitcost-grid-frozen')} frozen-mode loss grid, {g['points']} points in batches of {g.get('batch')} "
                f"(dx = {g.get('dx')} m, {g.get('devices')} device): {f3(g.get('points_per_s'), '.4g')} points/s vmapped "
                f"against {f3(g.get('serial_points_per_s'), '.4g')} points/s in a serial loop of the jitted single-point "
                f"loss ({f3(g.get('speedup'))}×; results equal to {f3(g.get('max_rel_diff_vs_serial'), '.1e')}).", ""]
    b = d.get("batch") or {}
    if b.get("rows"):
        out += [f"Coupled-mode batches (dx = {b.get('dx')} m, a {b.get('window_ms')} ms burn window, {b.get('steps')} steps): "
                "`jax.vmap` over B parameter sets against a loop of B jitted single runs:", "",
                table(["id", "B", "vmapped s", "serial s", "vmapped evals/s", "serial evals/s", "speed-up", "max abs diff"],
                      [[anchor(f"fitcost-batch-B{r['B']}"), r["B"], f3(r.get("vmap_s")), f3(r.get("serial_s")),
                        f3(r.get("vmap_evals_per_s")), f3(r.get("serial_evals_per_s")), f3(r.get("speedup")),
                        f3(r.get("max_abs_diff"), ".1e")] for r in b["rows"]]), ""]
    return out


# ---------------------------------------------------------------------------------------------
def section_verify(V, current):
    """Two-phase accuracy figures (bench_verify.py): convergence studies, jump conditions,
    conservation, the inert cloud in experiment 6."""
    md = ["## 6. Two-phase verification", ""]
    if V is None:
        return md + ["**Pending.** `results/verify.json` is missing (run `python benchmarks/bench_verify.py`).", ""]
    pv = provenance(V, current)
    md += ([pv, ""] if pv else []) + ["Accuracy figures of the particle phase that docs/two_phase.md quotes (`benchmarks/bench_verify.py`; "
           "its docstring defines each row). Wall times here are single runs, not benchmarks.", ""]
    rows = {r["id"]: r for r in V.get("rows", [])}
    conv = []
    for key in ("verify-dustywave", "verify-dustywave_strong", "verify-dustyshock"):
        r = rows.get(key)
        if not r:
            continue
        res = "N" if "dustywave" in key else "dx"
        for i, p in enumerate(r["points"]):
            og = r["order_gas"][i - 1] if i > 0 else None
            od = r["order_dust"][i - 1] if i > 0 else None
            extra = (f"amp {pct(p.get('gas_amplitude_error'))}, phase {f3(p.get('gas_phase_error_rad'))} rad"
                     if "gas_amplitude_error" in p else f"shock at {f3(p.get('shock_x'), '.5g')} (exact {f3(p.get('shock_x_exact'), '.5g')})")
            conv.append([anchor(f"{key}-{res}{p[res]:g}".replace(".", "p")), r["scene"], f"{res} = {p[res]:g}",
                         f3(p["gas_velocity_l1"]), f3(og), f3(p["dust_velocity_l1"]), f3(od), extra,
                         "yes" if p.get("finite") else "**NO**"])
    if conv:
        md += ["### Convergence against analytic two-phase solutions", "",
               table(["id", "scene", "resolution", "gas v L1", "order", "dust v L1", "order", "also", "finite"], conv), ""]
    r = rows.get("verify-relaxed-jump")
    if r:
        md += ["### Relaxed state behind a dusty shock against the mixture's Rankine–Hugoniot jump", "",
               table(["id", "quantity", "numerical", "relaxed (exact)", "relative error"],
                     [[anchor(f"verify-relaxed-{k}".replace("_", "")), k, f3(r["numerical"][k], ".6g"),
                       f3(r["relaxed"][k], ".6g"), pct(v)] for k, v in r["rel_error"].items()]), ""]
    cons = [rows[k] for k in ("verify-conservation-gas", "verify-conservation-split") if k in rows]
    if cons:
        md += ["### Closed tube, every coupling term on (drag, heat, radiation, collisions)", "",
               table(["id", "drag heating to", "mass change", "energy change", "max T_d K"],
                     [[anchor(c["id"]), c["drag_heating"], f3(c["mass_rel_change"], ".2e"),
                       f3(c["energy_rel_change"], ".2e"), f3(c["max_particle_temperature_K"], ".4g")] for c in cons]), ""]
    comb = [rows[k] for k in ("verify-burnout-conservation", "verify-heat-release") if k in rows]
    if comb:
        md += ["### Burning cloud in a closed box (`burn_box`)", "",
               table(["id", "check", "burnt", "figure"],
                     [[anchor(c["id"]), "complete K&V burnout: mass / energy change" if "mass_rel_change" in c
                       else f"O&H, heat release Q = {c['Q_J_kg']:g} J/kg: max abs(E(t) − E(0) − Q·burnt(t))",
                       pct(c["burnt_fraction"]),
                       (f"{f3(c['mass_rel_change'], '.2e')} / {f3(c['energy_rel_change'], '.2e')}" if "mass_rel_change" in c
                        else f"{f3(c['max_error_rel_to_E'], '.2e')} of E, {f3(c['max_error_rel_to_released'], '.2e')} of the heat released")]
                      for c in comb]), ""]
    grads = [r for k, r in rows.items() if k.startswith("verify-grad-")]
    if grads:
        md += ["### Gradients through the reactive run against central differences (`burn_box`)", "",
               table(["id", "model", "parameter", "value", "FD step", "burnt share", "jax.grad", "central FD", "relative difference"],
                     [[anchor(g["id"]), g["model"], g["param"], f3(g["value"], ".4g"), f3(g["fd_step"], ".2g"), pct(g["burnt"]),
                       f3(g["grad"], ".6g"), f3(g["fd"], ".6g"), f3(g["rel_diff"], ".2e")] for g in grads]), ""]
    r = rows.get("verify-exp6-inert")
    if r:
        names = list(r["change_overall"])
        md += [f"### exp6 with the inert cloud against the gas alone (dx = {r['dx'] * 1e3:g} mm, to {r['t_end'] * 1e3:g} ms)", "",
               "Largest change of the 0.25 ms median pressure, before the shock reflected through the cloud "
               "reaches the sensor, over the whole run, and over the whole run with drag alone:", "",
               table(["id", "sensor", "before reflected wave", "whole run", "whole run (drag only)"],
                     [[anchor(f"verify-exp6-inert-{n}"), n, pct(r["change_before_reflected"][n]), pct(r["change_overall"][n]),
                       pct(r["change_overall_drag_only"][n])] for n in names]), "",
               table(["id", "figure", "value", "paper / reference"],
                     [[anchor("verify-exp6-inert-p5"), "p5 at S8, cloud / gas − 1 (all terms)", pct(r["p5_change"]),
                       "paper: slightly higher"],
                      [anchor("verify-exp6-inert-p5-drag"), "p5 at S8, cloud / gas − 1 (drag only)",
                       pct(r["p5_change_drag_only"]), "paper: slightly higher"],
                      [anchor("verify-exp6-inert-dv1"), "max relative velocity, first peak", f3(r["dv_first_peak_m_s"], ".4g") + " m/s",
                       "u2 of the incident shock"],
                      [anchor("verify-exp6-inert-dv2"), "max relative velocity, second peak",
                       f"{f3(r['dv_second_peak_m_s'], '.4g')} m/s at {f3((r['dv_second_peak_t_s'] or 0) * 1e3, '.4g')} ms",
                       "paper: as high as 200 m/s"],
                      [anchor("verify-exp6-inert-Td"), "max T_d at the incident reflection",
                       f"{f3(r['max_Td_at_reflection_K'], '.4g')} K (from {f3(r['max_Td_initial_K'], '.4g')} K)",
                       "particles heat before the reflection"]]), ""]
    md += _sensor_diagnostics(os.path.join(os.path.dirname(os.path.abspath(__file__)), "results"))
    return md


def _sensor_diagnostics(resdir):
    """Tables of the two exp6 sensor diagnostics (not run by run.py; each names its own command and date)."""
    md = []
    A = load(os.path.join(resdir, "sensor_anatomy.json"))
    if A and A.get("runs"):
        md += [f"### exp6 sensors taken apart (`{A.get('command')}`, {A.get('date')}; not re-run by this command)", "",
               "Arrival of the wave reflected at the end wall (gas alone), its delay with the cloud (all terms), the median "
               "level 0.05–0.25 ms behind it (cloud / gas − 1) and the largest 0.25 ms median change, per resolution "
               "(definitions: `benchmarks/sensor_anatomy.py`):", ""]
        head = ["id", "sensor", "arrival (gas)"]
        for run in A["runs"]:
            head += [f"delay, dx {run['dx'] * 1e3:g} mm", f"level behind, dx {run['dx'] * 1e3:g} mm",
                     f"largest change, dx {run['dx'] * 1e3:g} mm"]
        rows = []
        for k, sen in enumerate(A["runs"][0]["sensors"]):
            arr = sen.get("arrival_s", {}).get("gas")
            unit = lambda v, scale, spec, u: "—" if v is None else f3(v * scale, spec) + u  # noqa: E731
            row = [anchor(f"anatomy-exp6-{sen['sensor']}"), sen["sensor"], unit(arr, 1e3, ".5g", " ms")]
            for run in A["runs"]:
                r = run["sensors"][k]
                d = (r.get("delay_s") or {}).get("inert")
                row += [unit(d, 1e6, ".3g", " µs"), pct((r.get("level_after") or {}).get("inert")),
                        pct(((r.get("largest_change") or {}).get("inert") or {}).get("change"))]
            rows.append(row)
        md += [table(head, rows), ""]
        sp = A["runs"][0].get("reflected_wave_speeds") or []
        if sp:
            md += ["Mean lab speed of the reflected wave between sensors (gas alone): " + ", ".join(
                f"{x['between'][0]}→{x['between'][1]} {x['speed_m_s']:.0f} m/s" for x in sp)
                + f" (ideal {A['runs'][0].get('ideal_reflected_speed_m_s', 0):.0f} m/s).", ""]
    for name, pre in (("s8_windows.json", "s8-"), ("s8_windows_dx2mm.json", "s8-dx2mm-"),
                      ("s8_windows_variants.json", "s8-variants-")):
        md += _s8_section(load(os.path.join(resdir, name)), pre)
    return md


def _s8_section(W, pre):
    md = []
    if W and W.get("rows"):
        tags = [k for k in W["rows"][0] if k not in ("window_ms", "n")]
        md += [f"### S8 with the cloud, window by window, per modelling choice, to {1e3 * W.get('t_end', 0):g} ms "
               f"(`{W.get('command')}`, {W.get('date')}; not re-run by this command)", "",
               f"Mean S8 pressure, cloud / gas − 1, in windows after the gas-only reflection (dx = {1e3 * W.get('dx', 0):g} mm); the variants "
               "change one setting of exp6_inert each (`benchmarks/s8_windows.py`):", "",
               table(["id", "variant"] + [f"{a:g}–{b:g} ms" for a, b in (r["window_ms"] for r in W["rows"])] + ["p5 plateau"],
                     [[anchor(f"{pre}{t.replace('_', '-')}"), t] + [pct(r.get(t)) for r in W["rows"]]
                      + [pct((W.get("p5_change") or {}).get(t))] for t in tags]), ""]
    return md


# ---------------------------------------------------------------------------------------------
STEP_LABELS = {"fixed": "lagged, fixed cfl 0.3 (exp6: 0.2; the scenes' default)", "adaptive": "lagged, adaptive cfl 0.5",
               "hancock_fixed": "Hancock, fixed cfl 2.0", "hancock_mc_fixed": "Hancock + MC, fixed cfl 2.0",
               "hancock_adaptive": "Hancock, adaptive cfl 0.9", "hancock_mc_adaptive": "Hancock + MC, adaptive cfl 0.9"}


def _ens_summary(d):
    """A twin ensemble's record count and how many landed within 10 %: its ``summary``, or counted from its
    rows where the file has none (an ensemble stopped before its end, its rows read from the log)."""
    s = d.get("summary")
    if s and "n" in s and "within_10pct" in s:
        return s
    errs = [r.get("rel_err") for r in d.get("rows", [])]
    return dict(n=len(errs), within_10pct=sum(1 for e in errs if e is not None and abs(e) <= 0.1))


def section_step(repo_results):
    """The time step and the gas predictor against PyClaw, side by side in one run
    (``benchmarks/adaptive_dt.py``: results/hancock_riemann.json, results/hancock_exp6.json); not re-run by
    ``run.py``: its own command is named."""
    R = load(os.path.join(repo_results, "hancock_riemann.json"))
    E = load(os.path.join(repo_results, "hancock_exp6.json"))
    if R is None and E is None:
        return []
    md = ["## 7. Time step and gas predictor against PyClaw", ""]
    if R is not None:
        rr = R["riemann"]
        md += [f"`{R.get('command')}` at {R.get('date')} (load average before {R.get('loadavg_before')}; not re-run "
               "by `run.py`). diffsph rows: a warm-up, then the median of the repeats; PyClaw Roe/MC in the same "
               "process run, `Controller.run()` only. Settings of each variant: `VARIANTS` in "
               "`benchmarks/adaptive_dt.py`; the Hancock predictor: docs/design.md, \"The predictor\".", ""]
        rows = []
        for r in rr["rows"] + [dict(x, mode="pyclaw") for x in rr.get("pyclaw", []) if isinstance(rr.get("pyclaw"), list)]:
            rid = f"step-{r['problem']}-{r['mode']}-n{r['n']}"
            rows.append([anchor(rid), r["problem"], r["n"], "PyClaw Roe/MC" if r["mode"] == "pyclaw" else
                         STEP_LABELS.get(r["mode"], r["mode"]), r.get("steps"), f3(r.get("wall_s")),
                         f3(r.get("l1_density")), f3(r.get("T2_err")), f3(r.get("blip"))])
        md.append(table(["id", "problem", "n", "variant", "steps", "wall s", "density L1", "T2 err", "contact blip"], rows))
        md += ["", "Time to PyClaw's error: diffsph's wall time at PyClaw's density L1 (log-log interpolation along "
               "each variant's rows) over PyClaw's wall time (< 1: diffsph faster at equal error; blank: PyClaw's L1 "
               "outside that variant's range).", ""]
        tt = rr.get("time_to_equal_error") or []
        modes = [m for m in STEP_LABELS if any(f"{m}_over_pyclaw" in e for e in tt)]
        trows = []
        for e in tt:
            trows.append([anchor(f"step-equal-error-{e['problem']}-n{e['pyclaw_n']}"), e["problem"], e["pyclaw_n"],
                          f3(e["pyclaw_l1"]), f3(e["pyclaw_wall_s"])] +
                         [f3(e.get(f"{m}_over_pyclaw")) for m in modes])
        md.append(table(["id", "problem", "PyClaw n", "PyClaw L1", "PyClaw wall s"] + [STEP_LABELS[m] for m in modes], trows))
        md.append("")
    if E is not None and E.get("exp6"):
        ex = E["exp6"]
        rounds = int(ex.get("rounds") or 1)
        how = ("one run each; wall includes compilation" if rounds == 1 else
               f"{rounds} runs each in one process, order alternated: cold = the first (with compilation), "
               "warm = the median of the others; speed-ups are ratios to the fixed row's")
        md += [f"`exp6_inert` to 25 ms at the scene's dx (4 mm): `{E.get('command')}` at {E.get('date')} ({how}).", ""]
        erows = []
        for k, r in ex.items():
            if k == "compare" or not isinstance(r, dict):
                continue
            c = ex["compare"].get(k, {}) if isinstance(ex.get("compare"), dict) else {}
            row = [anchor(f"step-exp6_inert-{k}"), STEP_LABELS.get(k, k), r["steps"], f3(r["wall_s"]),
                   f3(c.get("speedup")) if c else "1"]
            if rounds > 1:
                row += [f3(r.get("warm_wall_median_s")), f3(c.get("speedup_warm_median")) if c else "1"]
            row += [f3(r.get("cfl_min")), f3(r.get("cfl_max")), f3(r.get("p5_Pa")), f3(r.get("T5_K")),
                    f3(r.get("max_particle_temperature_K"), ".6g"), f3(c.get("max_Td_diff_K")) if c else "0"]
            erows.append(row)
        head = ["id", "variant", "steps", "wall s" + (" (cold)" if rounds > 1 else ""),
                "speed-up" + (" (cold)" if rounds > 1 else "")]
        if rounds > 1:
            head += ["wall s (warm)", "speed-up (warm)"]
        md.append(table(head + ["Courant min", "Courant max", "p5 Pa", "T5 K", "max T_d K", "max T_d - fixed K"], erows))
        md.append("")
    return md


def step_key_figures(repo_results):
    R = load(os.path.join(repo_results, "hancock_riemann.json"))
    if R is None:
        return []
    out = []
    for e in R["riemann"].get("time_to_equal_error") or []:
        parts = [f"{STEP_LABELS[m]} {f3(e[f'{m}_over_pyclaw'])}x" for m in ("fixed", "hancock_fixed", "hancock_mc_fixed")
                 if e.get(f"{m}_over_pyclaw") is not None]
        if parts:
            out.append(f"{e['problem']}: wall time to PyClaw Roe/MC's density L1 at {e['pyclaw_n']} cells, over "
                       f"PyClaw's: " + ", ".join(parts) + f" ([§7](#step-equal-error-{e['problem']}-n{e['pyclaw_n']}))")
    return out


def key_figures(P, peers, S, G):
    """Headline numbers, each linked to its row."""
    out = []
    rows = (P or {}).get("rows", [])
    prs = [r for r in (peers or {}).get("results", []) if str(r.get("status", "")).startswith("ok")]
    for prob in ("sod", "strong"):
        ours = [r for r in rows if r["problem"] == prob and r["scheme"] == "gsph" and r["finite"]]
        for o in ours:
            n = o["particles"]
            ps = [r for r in prs if r["problem"] == prob and r.get("n_particles", r.get("resolution")) == n
                  and num(r.get("L1_rho"))]
            if not ps:
                continue
            sph = [r for r in ps if r["peer"] == "pysph"]
            fv = [r for r in ps if r["peer"] == "clawpack"]
            txt = (f"{prob}, {n} particles: diffsph gsph L1 [{f3(o['l1_density'])}](#{o['id']}) in "
                   f"{f3(o['wall_s'])} s")
            if sph:
                b = min(sph, key=lambda r: r["L1_rho"])
                txt += (f"; best PySPH scheme {b['scheme']} ({b.get('setup_label')}) [{f3(b['L1_rho'])}](#{peer_id(b)}) "
                        f"in {f3(b['wall_s'])} s")
            for c in fv:
                txt += f"; PyClaw {c['scheme']} [{f3(c['L1_rho'])}](#{peer_id(c)}) in {f3(c['wall_s'])} s"
            out.append(txt)
    ex = [r for r in rows if r["problem"] == "exp6" and r["finite"] and num(r.get("err_max"))]
    if ex:
        r = min(ex, key=lambda r: r["resolution"])
        out.append(f"exp6 (dx = {r['resolution']:g} m, {f3(r['wall_s'])} s): Mach / p5 / T5 within "
                   f"[{pct(r['shock_mach_rel_err'])} / {pct(r['p5_Pa_rel_err'])} / {pct(r['T5_K_rel_err'])}](#{r['id']}) "
                   "of ideal theory")
    ei = [r for r in rows if r["problem"] == "exp6_inert" and not r.get("reference") and num(r.get("err_mean_K"))]
    if ei:
        out.append("exp6_inert max particle temperature history, mean error against the converged run: " + ", ".join(
            f"[{f3(r['err_mean_K'])} K](#{r['id']}) at dx = {r['resolution']:g} m ({f3(r['wall_s'])} s)" for r in ei))
    n = (S or {}).get("n", [])
    big = [r for r in n if r["scheme"] == "gsph" and r["N"] == max((x["N"] for x in n), default=0)]
    if big:
        out.append(f"gsph cost at N = {big[0]['N']}: " + ", ".join(
            f"[{f3(r['ns_per_particle_step'])} ns](#{r['id']}) per particle-step ({r['dtype']})" for r in big))
    ph = (S or {}).get("physics", [])
    if len(ph) > 1:
        out.append("cost relative to gas only at equal gas resolution: " + ", ".join(
            f"{r['variant']} [{f3(r['ratio_to_gas'])}×](#{r['id']})" for r in ph[1:]))
    ad = (S or {}).get("ad", [])
    if ad:
        L = max(r["steps"] for r in ad)
        at = [r for r in ad if r["steps"] == L and r["mode"] != "primal" and num(r.get("ratio_to_primal"))]
        if at:
            out.append(f"derivative / forward time at {L} steps: " + ", ".join(
                f"{r['mode']} [{f3(r['ratio_to_primal'])}×](#{r['id']}) (XLA temp {f3(r.get('xla_temp_MiB'), '.4g')} MiB)"
                for r in at))
    for src, sp in ((G or {}).get("speedup") or {}).items():
        out.append(f"grid ({src}) throughput, 2 CPU devices / 1: [{sp['ratio_2_over_1']:.2f}×](#{sp['id']}) "
                   f"(target 1.6×: {'met' if sp['meets_target'] else 'not met'})")
    return out


# ---------------------------------------------------------------------------------------------
def write_report(outdir, meta, data, runs):
    """meta: header of run.py; data: name -> (json or None, current: bool); runs: per-benchmark run info."""
    resdir = os.path.join(outdir, "results")
    os.makedirs(resdir, exist_ok=True)
    repo_results = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
    P, pc = data.get("pareto", (None, False))
    peers, prc = data.get("peers", (None, False))
    S, sc = data.get("scaling", (None, False))
    G, gc = data.get("grid", (None, False))
    gas = data.get("gas_files", [])
    fitc = data.get("fit_costs")
    m = meta["machine"]
    v = meta["versions"]
    md = ["# diffsph benchmark results", "",
          f"Produced by **`{meta['command']}`** ({'quick smoke mode: tiny settings, the numbers are not meaningful' if meta['quick'] else 'full settings'}), "
          f"started {meta['date']}, {meta.get('total_s', 0):.0f} s in all."
          + ("" if set(runs) >= {"pareto", "peers", "grid", "verify", "scaling"} else
             f" **A partial run:** this command measured only {', '.join(runs)}; every other section comes from an "
             "earlier invocation, named (command, date, load) at the top of that section.")
          + (f" Re-rendered from the same JSON (nothing re-measured) by `{meta['rerendered']['command']}` at "
             f"{meta['rerendered']['date']}." if meta.get("rerendered") else ""), "",
          f"- machine: {m['cpu_model']}, {m['cores']} cores ({m.get('usable_cores')} usable), {m.get('memory_gib')} GiB "
          f"memory, {m['platform']}",
          f"- **load average (1, 5, 15 min) before: {meta['loadavg_before']}, after: {meta.get('loadavg_after')}** — "
          "the machine was shared with other work while this ran; wall times are inflated by an unknown, "
          "time-varying factor, and ratios taken side by side are more trustworthy than absolute times."
          if (meta['loadavg_before'] or [0])[0] > 0.5 * (m['cores'] or 1) else
          f"- load average before: {meta['loadavg_before']}, after: {meta.get('loadavg_after')}",
          "- versions: " + ", ".join(f"{k} {val}" for k, val in v.items()),
          "- benchmarks run by this command: " + ", ".join(
              f"{k} ({r['status']}, {r.get('seconds', 0):.0f} s, load {r.get('loadavg_before')} → {r.get('loadavg_after')})"
              for k, r in runs.items()),
          ""]
    fails = {k: r for k, r in runs.items() if r["status"] not in ("ok", "absent")}
    if fails:
        md += ["**Failures in this run:**", ""] + [f"- `{k}`: {r['status']}: {r.get('detail', '')}" for k, r in fails.items()] + [""]
    md += ["Every row has an id; link to it as `benchmarks/RESULTS.md#<id>`.", ""]
    errors = []

    def guard(title, fn, *args):
        try:
            return fn(*args)
        except Exception as e:  # noqa: BLE001 - a malformed JSON must not stop the report
            errors.append(f"{title}: {type(e).__name__}: {e}")
            return [f"## {title}", "", f"**Could not render this section:** `{type(e).__name__}: {e}`", ""]

    kf = guard("Key figures", key_figures, P, peers, S, G)
    kf = (kf or []) + (guard("Key figures (time step)", step_key_figures, repo_results) or [])
    if kf:
        md += ["## Key figures", ""] + [f"- {x}" for x in kf] + [""]
    body = []
    body += guard("1. Error against wall time (Pareto)", section_pareto, P, peers, resdir, pc, prc)
    body += guard("2. Peers side by side", section_peers, P, peers, prc, runs.get("peers"))
    body += guard("3. Cost scaling", section_scaling, S, resdir, sc, gas)
    body += guard("4. Grids across devices", section_grid, G, gc)
    body += guard("5. Fitting", section_fit, resdir, repo_results, fitc)
    body += guard("6. Two-phase verification", section_verify, *data.get("verify", (None, False)))
    body += guard("7. Time step and gas predictor against PyClaw", section_step, repo_results)
    body += ["## Reproduce", "", "```bash", "pip install -e '.[bench]'   # plus the peers: see benchmarks/peers/README.md",
             "python benchmarks/run.py          # full (this file)", "python benchmarks/run.py --quick  # smoke check",
             "```", ""]
    text = "\n".join(md + body)
    path = os.path.join(outdir, "RESULTS.md")
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)
    return path, errors
