#!/usr/bin/env python
"""docs/camera/camera_chain.png: frames of the shipped SYNTHETIC record (fitting/data/exp6_camera), the
regions of interest of docs/camera.md, and the extracted curve against the run's own intensity curve.

Usage (repository root): ``python docs/camera/figure.py``  (needs the camera extra and matplotlib)
"""
from __future__ import annotations

import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REC = os.path.join(ROOT, "fitting", "data", "exp6_camera")
CSV = os.path.join(ROOT, "fitting", "data", "exp6_camera_curve.csv")
OUT = os.path.join(ROOT, "docs", "camera", "camera_chain.png")
ROIS = {"default (whole frame)": (0, 120, 0, 96), "roi_cloud 60:116": (60, 116, 0, 96),
        "roi_cut 92:116": (92, 116, 0, 96)}


def main():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import tifffile

    from diffsph.fit.data import load_curve

    frames = tifffile.imread(os.path.join(REC, "frames.tif"))
    truth = json.load(open(os.path.join(REC, "truth.json")))
    c = load_curve(CSV)
    prov = json.load(open(os.path.splitext(CSV)[0] + ".json"))
    sat = [f["frame"] for f in prov["saturation"]["frames"]]
    t_ms = np.asarray(truth["frames"]["exposure_centre_from_reflection_s"]) * 1e3
    show = [10, 60, 72, sat[1] if len(sat) > 1 else int(np.argmax(c.y))]
    fig = plt.figure(figsize=(12, 7.2))
    gs = fig.add_gridspec(2, len(show), height_ratios=[1, 1.25], hspace=0.35, wspace=0.15)
    full = 2 ** truth["camera"]["sensor"]["bit_depth"] - 1
    colours = ["w", "tab:orange", "tab:red"]
    for k, i in enumerate(show):
        ax = fig.add_subplot(gs[0, k])
        im = ax.imshow(frames[i], cmap="gray", vmin=truth["camera"]["sensor"]["black"] - 10, vmax=full)
        s = np.argwhere(frames[i] >= full)
        if len(s):
            ax.plot(s[:, 1], s[:, 0], "s", ms=1.5, mfc="none", mec="tab:cyan", mew=0.5)
        for (name, (x0, x1, y0, y1)), col in zip(ROIS.items(), colours):
            ax.add_patch(plt.Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0, y1 - y0, fill=False, ec=col, lw=1.0,
                                       ls="-" if k else "--", label=name if k == 0 else None))
        ax.set_title(f"frame {i}: t = {t_ms[i]:+.2f} ms" + (" (saturated)" if i in sat else ""), fontsize=9)
        ax.set_xticks([0, 60, 119])
        ax.set_yticks([0, 48, 95])
        if k == 0:
            ax.set_ylabel("row (tube height)")
            ax.legend(fontsize=6.5, loc="lower left", framealpha=0.6)
        ax.set_xlabel("column (x along the tube)", fontsize=8)
    fig.colorbar(im, ax=fig.axes[: len(show)], shrink=0.8, label="DN (12-bit)")
    ax = fig.add_subplot(gs[1, :])
    own = np.asarray(truth["frames"]["intensity_records"])
    scale = np.dot(c.y, own) / np.dot(own, own)
    ax.plot(t_ms, own * scale, "-", color="0.5", lw=2.5, label="run's own burn_rate record, exposure mean (scaled)")
    ax.errorbar(c.t * 1e3, c.y, yerr=c.sigma, fmt=".", ms=3, color="k", elinewidth=0.8,
                label="diffsph curve (DN summed over the ROI) +- sigma")
    for j, i in enumerate(sat):
        ax.plot(c.t[i] * 1e3, c.y[i], "o", mfc="none", mec="tab:cyan", ms=9, label="saturated frame" if j == 0 else None)
    ax.axvspan(t_ms[0], 0, color="tab:blue", alpha=0.08, label="background window (auto: before the reflection)")
    ax.axvline(-0.5, color="0.3", ls=":", lw=1)
    ax.axvline(4.0, color="0.3", ls=":", lw=1, label="fit window")
    ax.set_xlabel("time after the shock's reflection at the end wall [ms] (from sensors.csv, S8, half-rise)")
    ax.set_ylabel("intensity [DN]")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("SYNTHETIC record (rendered by diffsph render from a simulation; not measured data)", fontsize=10)
    fig.savefig(OUT, dpi=110, bbox_inches="tight")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    sys.exit(main())
