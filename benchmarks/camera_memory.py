#!/usr/bin/env python
"""Peak resident memory of ``diffsph curve`` against the record's length (issue 16: memory must stay bounded).

Writes two 16-bit 512 x 512 TIFF stacks with tifffile, frame by frame: the full record (``--frames``,
default 4000 frames = 2.1 GB) and its first quarter. Each frame is a dark background (black level
100 DN plus a glow) with read-noise-like scatter (a bank of 16 pre-drawn noise frames, cycled) and a
Gaussian blob whose brightness follows a burn pulse after frame 200 (frames 0-199 are the
pre-ignition background). ``diffsph curve`` then runs on each in a fresh subprocess, and the peak
resident set size of that process (``ru_maxrss`` from ``os.wait4``) is recorded, with its wall time.

Writes ``benchmarks/results/camera_memory.json`` (machine, date, command, per length: frames, bytes,
peak RSS, wall time). The records are deleted afterwards unless ``--keep``.

Usage: ``python benchmarks/camera_memory.py [--frames 4000] [--dir /tmp/camera_memory]``
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402


def write_record(path, n, H=512, W=512, seed=0):
    import numpy as np
    import tifffile

    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W]
    base = 100.0 + 30.0 * np.exp(-((xx - 150) ** 2 + (yy - 256) ** 2) / (2 * 120.0 ** 2))
    blob = np.exp(-((xx - 380) ** 2 + (yy - 256) ** 2) / (2 * 40.0 ** 2))
    bank = [rng.normal(0.0, 3.0, (H, W)) for _ in range(16)]
    with tifffile.TiffWriter(path, bigtiff=True) as tw:
        for i in range(n):
            k = (i - 200) / 300.0
            amp = 3000.0 * k * np.exp(1.0 - k) if k > 0 else 0.0
            fr = np.clip(np.rint(base + amp * blob + bank[i % 16]), 0, 65535).astype(np.uint16)
            tw.write(fr, contiguous=True, metadata=None)
    return os.path.getsize(path)


def measure(record, out_csv):
    cmd = [sys.executable, "-m", "diffsph", "curve", record, "--out", out_csv, "--fps", "20000", "--exposure",
           "40e-6", "--zero-frame", "200", "--gain", "0.25", "--no-progress"]
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    out, err = p.stdout.read().decode(), p.stderr.read().decode()
    rc = os.waitstatus_to_exitcode(status)
    if rc != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {rc}: {err.strip()}")
    return dict(command=" ".join(cmd[1:]), peak_rss_MiB=ru.ru_maxrss / 1024.0, wall_s=wall, stdout=out.strip())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=4000)
    ap.add_argument("--dir", default="/tmp/camera_memory")
    ap.add_argument("--keep", action="store_true")
    ap.add_argument("--out", default=os.path.join(C.ROOT, "benchmarks", "results", "camera_memory.json"))
    args = ap.parse_args(argv)
    os.makedirs(args.dir, exist_ok=True)
    rows = []
    for n in (args.frames // 4, args.frames):
        rec = os.path.join(args.dir, f"record_{n}.tif")
        t0 = time.perf_counter()
        size = write_record(rec, n)
        gen = time.perf_counter() - t0
        m = measure(rec, os.path.join(args.dir, f"curve_{n}.csv"))
        rows.append(dict(frames=n, width=512, height=512, dtype="uint16", bytes=size, write_s=gen, **m))
        print(f"{n} frames ({size / 2**30:.2f} GiB): peak RSS {m['peak_rss_MiB']:.0f} MiB, {m['wall_s']:.0f} s", flush=True)
        if not args.keep:
            os.unlink(rec)
    res = dict(date=C.now_iso(), command="python benchmarks/camera_memory.py " + " ".join(argv or sys.argv[1:]),
               machine=C.machine_info(), loadavg=C.loadavg(), records=rows,
               rss_ratio_full_to_quarter=rows[1]["peak_rss_MiB"] / rows[0]["peak_rss_MiB"],
               note="synthetic generated records (a glow, cycled noise frames and a Gaussian burn pulse); peak RSS "
                    "of the diffsph curve process (os.wait4 ru_maxrss)")
    with open(args.out, "w") as f:
        json.dump(res, f, indent=1)
        f.write("\n")
    print(f"wrote {args.out}: RSS ratio full/quarter = {res['rss_ratio_full_to_quarter']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
