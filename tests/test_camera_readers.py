"""`diffsph curve` on real files written by each library (tifffile, imageio/Pillow, imageio-ffmpeg, pyMRAW),
and its one-line errors. Needs the optional extra ``camera`` (pip install ".[test,camera]")."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from inprocess import invoke
from diffsph.fit.data import load_curve

pytestmark = pytest.mark.extra  # needs the optional extra diffsph[camera]; .ci/run's second environment
tifffile = pytest.importorskip("tifffile", reason="the camera extra is not installed (pip install '.[camera]')")
iio = pytest.importorskip("imageio.v3", reason="the camera extra is not installed (pip install '.[camera]')")

N, H, W, N_BG = 24, 20, 30, 8
FPS = 1000.0


def frames(peak=2000.0, base=100.0):
    """(N, H, W) float frames: a glow gradient plus a signal square; its summed light per frame."""
    yy, xx = np.mgrid[0:H, 0:W]
    glow = base + 0.5 * xx + 0.3 * yy
    k = np.arange(N) - N_BG
    amp = np.where(k >= 0, peak * (k + 1) * np.exp(-(k + 1) / 5.0) / (5.0 / np.e), 0.0)
    sq = np.zeros((H, W))
    sq[5:12, 14:22] = 1.0
    F = glow[None] + amp[:, None, None] * sq[None]
    return F, amp * sq.sum()


def curve_args(path, out, *extra):
    return ["curve", *([path] if isinstance(path, (str, os.PathLike)) else path), "--out", out, "--fps", FPS,
            "--exposure", 1e-3, "--zero-frame", N_BG, "--no-sigma", "--no-progress", *extra]


def check_curve(out, expected, rtol=0.0, atol=1e-6):
    c = load_curve(out)
    assert c.n == N
    np.testing.assert_allclose(c.t, (np.arange(N) - N_BG) / FPS, atol=1e-12)
    np.testing.assert_allclose(c.y, expected, rtol=rtol, atol=atol)
    return c


def test_tiff_stack_16bit_gives_the_summed_light_exactly(tmp_path):
    F, light = frames()
    p = tmp_path / "stack.tif"
    tifffile.imwrite(p, np.rint(F).astype(np.uint16))
    rc, out, err = invoke(*curve_args(p, tmp_path / "c.csv"))
    assert rc == 0, err
    check_curve(tmp_path / "c.csv", np.rint(F).sum((1, 2)) - np.median(np.rint(F)[:N_BG], 0).sum(), atol=1e-9)
    # and that is the signal's light up to the rounding of the frames
    check_curve(tmp_path / "c.csv", light, atol=0.5 * H * W * 0.1 + 1.0)
    prov = json.loads((tmp_path / "c.json").read_text())
    assert prov["record"]["kind"] == "tiff" and prov["record"]["n_frames"] == N
    assert prov["inputs"][0]["sha256"] and prov["libraries"]["tifffile"] == tifffile.__version__


def test_tiff_packed_12bit_detects_its_saturation_level(tmp_path):
    pytest.importorskip("imagecodecs", reason="packed 12-bit TIFF needs imagecodecs (the camera extra)")
    F, _ = frames(peak=5000.0)
    D = np.clip(np.rint(F), 0, 4095).astype(np.uint16)
    p = tmp_path / "b12.tif"
    tifffile.imwrite(p, D, bitspersample=12)
    with tifffile.TiffFile(p) as t:
        assert t.pages[0].bitspersample == 12
    rc, out, err = invoke(*curve_args(p, tmp_path / "c.csv", "--saturated", "flag"))
    assert rc == 0, err
    prov = json.loads((tmp_path / "c.json").read_text())
    assert prov["saturation"]["level_DN"] == 4095
    expect = [i for i in range(N) if (D[i] >= 4095).any()]
    assert expect and [f["frame"] for f in prov["saturation"]["frames"]] == expect
    text = (tmp_path / "c.csv").read_text()
    assert f"# saturated frame {expect[0]} " in text


def test_tiff_sequence_8bit_in_natural_order(tmp_path):
    F, light = frames(peak=100.0, base=20.0)
    D = np.rint(F).astype(np.uint8)
    d = tmp_path / "seq"
    d.mkdir()
    for i in range(N):
        tifffile.imwrite(d / f"f{i}.tif", D[i])  # f10 sorts after f9 only naturally
    rc, out, err = invoke(*curve_args(d, tmp_path / "c.csv"))
    assert rc == 0, err
    check_curve(tmp_path / "c.csv", D.sum((1, 2)).astype(float) - np.median(D[:N_BG], 0).sum())


def test_png_sequence_16bit(tmp_path):
    F, _ = frames()
    D = np.rint(F).astype(np.uint16)
    files = []
    for i in range(N):
        files.append(tmp_path / f"frame_{i:03d}.png")
        iio.imwrite(files[-1], D[i])
    rc, out, err = invoke(*curve_args(files, tmp_path / "c.csv"))
    assert rc == 0, err
    check_curve(tmp_path / "c.csv", D.sum((1, 2)) - np.median(D[:N_BG], 0).sum())


def test_jpeg_sequence_within_its_compression(tmp_path):
    F, light = frames(peak=120.0, base=20.0)
    D = np.rint(F).astype(np.uint8)
    files = [tmp_path / f"j{i:02d}.jpg" for i in range(N)]
    for f, a in zip(files, D):
        iio.imwrite(f, a, quality=100)
    rc, out, err = invoke(*curve_args(files, tmp_path / "c.csv"))
    assert rc == 0, err
    c = load_curve(tmp_path / "c.csv")
    assert np.max(np.abs(c.y - light)) < 0.02 * light.max()


def test_mp4_video_frame_rate_from_the_file(tmp_path):
    """An exported video carries a playback rate (here 25 frames/s), read from the file when --fps is absent."""
    pytest.importorskip("imageio_ffmpeg", reason="video needs imageio-ffmpeg (the camera extra)")
    import imageio.v2 as iio2

    F, light = frames(peak=120.0, base=20.0)
    D = np.rint(F).astype(np.uint8)
    p = tmp_path / "v.mp4"
    w = iio2.get_writer(p, fps=25, codec="libx264", quality=None, ffmpeg_params=["-crf", "0"], macro_block_size=1)
    for a in D:
        w.append_data(np.repeat(a[:, :, None], 3, axis=2))
    w.close()
    rc, out, err = invoke("curve", p, "--out", tmp_path / "c.csv", "--exposure", 1e-3, "--zero-frame", N_BG,
                          "--no-sigma", "--no-progress")
    assert rc == 0, err
    prov = json.loads((tmp_path / "c.json").read_text())
    assert prov["time"]["fps"] == pytest.approx(25.0) and prov["record"]["kind"] == "video"
    c = load_curve(tmp_path / "c.csv")
    assert c.n == N
    np.testing.assert_allclose(c.t, (np.arange(N) - N_BG) / 25.0, atol=1e-12)
    assert np.max(np.abs(c.y - light)) < 0.01 * light.max()


@pytest.mark.parametrize("bits", [8, 16])
def test_mraw_written_by_pymraw(tmp_path, bits):
    pyMRAW = pytest.importorskip("pyMRAW", reason="Photron MRAW needs pyMRAW (the camera extra)")
    F, _ = frames(peak=100.0 if bits == 8 else 2000.0, base=20.0)
    D = np.rint(F).astype(np.uint8 if bits == 8 else np.uint16)
    mraw, cih = pyMRAW.save_mraw(D, str(tmp_path / "rec.cih"), bit_depth=bits,
                                 info_dict={"Record Rate(fps)": int(FPS), "Shutter Speed(s)": 0.001})
    args = [a for a in curve_args(cih, tmp_path / "c.csv") if a not in ("--fps", FPS, "--exposure", 1e-3)]
    rc, out, err = invoke(*args)
    assert rc == 0, err
    prov = json.loads((tmp_path / "c.json").read_text())
    assert prov["record"]["kind"] == "mraw" and prov["time"]["fps"] == FPS and prov["time"]["exposure_s"] == 0.001
    check_curve(tmp_path / "c.csv", D.sum((1, 2)).astype(float) - np.median(D[:N_BG], 0).sum())


def test_roi_mask_and_binning_keep_the_light_inside(tmp_path):
    F, light = frames()
    D = np.rint(F).astype(np.uint16)
    p = tmp_path / "s.tif"
    tifffile.imwrite(p, D)
    mask = np.zeros((H, W), np.uint8)
    mask[3:14, 12:25] = 255
    iio.imwrite(tmp_path / "mask.png", mask)
    sub = D[:, 3:14, 12:25].astype(float)
    expect = sub.sum((1, 2)) - np.median(sub[:N_BG], 0).sum()
    for extra in (["--roi", "12:25,3:14"], ["--mask", tmp_path / "mask.png"]):
        rc, out, err = invoke(*curve_args(p, tmp_path / "c.csv", *extra))
        assert rc == 0, err
        check_curve(tmp_path / "c.csv", expect, atol=1e-9)
    rc, out, err = invoke(*curve_args(p, tmp_path / "b.csv", "--roi", "12:25,3:14", "--bin", "4"))
    assert rc == 0, err
    b = load_curve(tmp_path / "b.csv")
    assert np.max(np.abs(b.y - expect)) < 0.5 * sub[0].size * 0.1 + 2  # only the median of sums differs
    assert b.y.max() == pytest.approx(expect.max(), rel=1e-3)


def test_hot_and_stuck_pixels_are_replaced_and_not_counted_as_saturation(tmp_path):
    F, light = frames()
    rng = np.random.default_rng(1)
    F = F + rng.normal(0, 2.0, F.shape)
    D = np.clip(np.rint(F), 0, 4095).astype(np.uint16)
    D[:, 2, 3] = 4095          # stuck at full scale
    D[:, 17, 25] += 900        # hot
    p = tmp_path / "s.tif"
    tifffile.imwrite(p, D)
    rc, out, err = invoke(*curve_args(p, tmp_path / "c.csv", "--bit-depth", "12"))
    assert rc == 0, err
    prov = json.loads((tmp_path / "c.json").read_text())
    assert prov["bad_pixels"]["stuck_saturated"] >= 1 and prov["bad_pixels"]["hot"] >= 1
    assert prov["saturation"]["frames"] == []
    c = load_curve(tmp_path / "c.csv")
    assert np.max(np.abs(c.y - light)) < 6 * 2.0 * np.sqrt(H * W)  # within the noise of the sum


def test_sigma_matches_the_scatter_of_a_noisy_record(tmp_path):
    """Poisson light (gain 0.5 DN/e-) + read noise: the residuals against the true light, divided by
    sigma, have unit spread."""
    rng = np.random.default_rng(4)
    n = 400
    yy, xx = np.mgrid[0:H, 0:W]
    glow = 60.0 + 80.0 * np.exp(-((xx - 8) ** 2 + (yy - 10) ** 2) / 60.0)
    sq = np.zeros((H, W))
    sq[5:12, 14:22] = 1.0
    k = np.arange(n) - 100
    amp = np.where(k > 0, 3000.0 * np.sin(np.pi * np.clip(k, 0, 300) / 300.0), 0.0)
    mu = glow[None] + amp[:, None, None] * sq[None]
    g = 0.5
    D = np.clip(np.rint(100 + g * rng.poisson(mu / g) + rng.normal(0, 2.0, mu.shape)), 0, 65535).astype(np.uint16)
    p = tmp_path / "s.tif"
    tifffile.imwrite(p, D)
    rc, out, err = invoke("curve", p, "--out", tmp_path / "c.csv", "--fps", FPS, "--zero-frame", 100,
                          "--background-max", 100, "--no-progress")
    assert rc == 0, err
    c = load_curve(tmp_path / "c.csv")
    prov = json.loads((tmp_path / "c.json").read_text())
    assert prov["noise_model"]["gain"]["value"] == pytest.approx(g, rel=0.1)
    r = c.y - amp * sq.sum()
    z = (r - np.mean(r[:100])) / c.sigma
    assert 0.85 < np.std(z[:100]) < 1.15 and 0.85 < np.std(z[150:350]) < 1.15


def test_reflection_time_zero_uses_the_fitters_half_rise_rule(tmp_path):
    from diffsph.host.measure import arrival_time

    F, _ = frames()
    p = tmp_path / "s.tif"
    tifffile.imwrite(p, np.rint(F).astype(np.uint16))
    ts = np.linspace(0.0, 0.03, 3001)
    ps = np.where(ts < 0.0123, 1.0e5, 4.0e5) + 1e3 * np.sin(ts * 3e3)
    (tmp_path / "sensors.csv").write_text("time_s,S7_Pa,S8_Pa\n" + "".join(
        f"{float(a)!r},{1e5!r},{float(b)!r}\n" for a, b in zip(ts, ps)))
    rc, out, err = invoke("curve", p, "--out", tmp_path / "c.csv", "--fps", FPS, "--exposure", 1e-3, "--no-sigma",
                          "--frame0-time", 0.005, "--reflection-from", tmp_path / "sensors.csv", "--background", "0:8",
                          "--no-progress")
    assert rc == 0, err
    tz = arrival_time(ts, ps, float(ps[0]))
    c = load_curve(tmp_path / "c.csv")
    np.testing.assert_allclose(c.t, 0.005 + np.arange(N) / FPS + 0.5e-3 - tz, atol=1e-12)


def test_provenance_comments_precede_the_header_and_the_loader_skips_them(tmp_path):
    F, _ = frames()
    p = tmp_path / "s.tif"
    tifffile.imwrite(p, np.rint(F).astype(np.uint16))
    invoke(*curve_args(p, tmp_path / "c.csv"))
    lines = (tmp_path / "c.csv").read_text().splitlines()
    head = lines.index("time_s,intensity")
    assert head > 5 and all(ln.startswith("# ") for ln in lines[:head])
    assert any("sha256" in ln for ln in lines[:head])
    assert load_curve(tmp_path / "c.csv").n == N


# ------------------------------------------------------------------------------------------ errors


def assert_one_line_error(rc, out, err, tmp_path, keep=(), needle=None):
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("diffsph: error: "), err
    if needle:
        assert needle in lines[0], lines[0]
    left = sorted(n for n in os.listdir(tmp_path) if n not in keep)
    assert left == [], left  # no output file, no temporary file


def _stack(tmp_path, name="s.tif", D=None):
    if D is None:
        D = np.rint(frames()[0]).astype(np.uint16)
    tifffile.imwrite(tmp_path / name, D)
    return tmp_path / name


@pytest.mark.parametrize("case", ["corrupt", "truncated", "empty"])
def test_bad_tiff_is_one_line_error_and_no_output(tmp_path, case):
    good = _stack(tmp_path, "good.tif")
    data = good.read_bytes()
    bad = tmp_path / "bad.tif"
    bad.write_bytes({"corrupt": os.urandom(len(data)), "truncated": data[: len(data) // 2], "empty": b""}[case])
    good.unlink()
    rc, out, err = invoke(*curve_args(bad, tmp_path / "c.csv"))
    assert_one_line_error(rc, out, err, tmp_path, keep=("bad.tif",),
                          needle={"corrupt": "cannot read as TIFF", "truncated": "truncated",
                                  "empty": "empty file"}[case])


@pytest.mark.parametrize("case", ["corrupt_png", "truncated_mraw", "corrupt_mp4"])
def test_bad_other_formats_are_one_line_errors(tmp_path, case):
    keep = []
    if case == "corrupt_png":
        D = np.rint(frames()[0]).astype(np.uint16)
        paths = []
        for i in range(N):
            paths.append(tmp_path / f"p{i:02d}.png")
            iio.imwrite(paths[-1], D[i])
        paths[5].write_bytes(paths[5].read_bytes()[:40])
        keep = [p.name for p in paths]
        target = paths
    elif case == "truncated_mraw":
        pyMRAW = pytest.importorskip("pyMRAW", reason="Photron MRAW needs pyMRAW (the camera extra)")
        D = np.rint(frames()[0]).astype(np.uint16)
        mraw, cih = pyMRAW.save_mraw(D, str(tmp_path / "rec.cih"), bit_depth=16,
                                     info_dict={"Record Rate(fps)": int(FPS)})
        with open(mraw, "r+b") as f:
            f.truncate(os.path.getsize(mraw) - 100)
        keep, target = ["rec.cih", "rec.mraw"], [cih]
    else:
        pytest.importorskip("imageio_ffmpeg", reason="video needs imageio-ffmpeg (the camera extra)")
        (tmp_path / "v.mp4").write_bytes(os.urandom(5000))
        keep, target = ["v.mp4"], [tmp_path / "v.mp4"]
    rc, out, err = invoke(*curve_args(target, tmp_path / "c.csv"))
    assert_one_line_error(rc, out, err, tmp_path, keep=keep)


def test_mismatched_frame_sizes(tmp_path):
    D = np.rint(frames()[0]).astype(np.uint16)
    paths = []
    for i in range(N):
        paths.append(tmp_path / f"p{i:02d}.png")
        iio.imwrite(paths[-1], D[i] if i != 11 else D[i][:, :-2])
    rc, out, err = invoke(*curve_args(paths, tmp_path / "c.csv"))
    assert_one_line_error(rc, out, err, tmp_path, keep=[p.name for p in paths], needle="mismatched frame sizes")
    with tifffile.TiffWriter(tmp_path / "m.tif") as tw:
        for i in range(N):
            tw.write(D[i] if i != 3 else D[i][:-1], metadata=None)
    rc, out, err = invoke(*curve_args(tmp_path / "m.tif", tmp_path / "c.csv"))
    assert_one_line_error(rc, out, err, tmp_path, keep=[p.name for p in paths] + ["m.tif"], needle="mismatched")


@pytest.mark.parametrize("extra, needle", [
    (["--roi", "0:31,0:20"], "outside the 30x20 frame"),
    (["--roi", "5:10,18:25"], "outside"),
    (["--zero-frame", "2"], "no pre-ignition frames"),
    (["--background", "30:40"], "outside the record"),
    (["--background", "6:14"], "pre-ignition"),
])
def test_setting_errors(tmp_path, extra, needle):
    rng = np.random.default_rng(0)
    D = np.rint(frames()[0] + rng.normal(0, 2, (N, H, W))).astype(np.uint16)
    p = _stack(tmp_path, D=D)
    args = curve_args(p, tmp_path / "c.csv", *extra)
    if "--zero-frame" in extra:  # the later flag wins in argparse; drop the default one
        i = args.index("--zero-frame")
        del args[i:i + 2]
    rc, out, err = invoke(*args)
    assert_one_line_error(rc, out, err, tmp_path, keep=["s.tif"], needle=needle)


@pytest.mark.parametrize("case", ["white", "after_background"])
def test_all_saturated_frames(tmp_path, case):
    if case == "white":  # a clipped record throughout
        D = np.full((N, H, W), 65535, np.uint16)
        D[:, ::2, ::3] = 65000
    else:  # dark background, then every frame clipped
        D = np.rint(frames()[0]).astype(np.uint16)
        D[N_BG:, 6:10, 15:20] = 65535
    p = _stack(tmp_path, D=D)
    rc, out, err = invoke(*curve_args(p, tmp_path / "c.csv"))
    assert_one_line_error(rc, out, err, tmp_path, keep=["s.tif"], needle="saturated")


def test_missing_reader_library_names_the_extra(tmp_path, monkeypatch):
    import sys

    p = _stack(tmp_path)
    monkeypatch.setitem(sys.modules, "tifffile", None)  # as if not installed
    rc, out, err = invoke(*curve_args(p, tmp_path / "c.csv"))
    assert_one_line_error(rc, out, err, tmp_path, keep=["s.tif"], needle='pip install "diffsph[camera]"')


def test_output_checked_before_the_work(tmp_path):
    p = _stack(tmp_path)
    rc, out, err = invoke(*curve_args(p, tmp_path / "missing" / "c.csv"))
    assert_one_line_error(rc, out, err, tmp_path, keep=["s.tif"], needle="does not exist")
