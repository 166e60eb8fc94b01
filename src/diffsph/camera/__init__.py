r"""From the camera to the fit: high-speed camera records <-> the fitter's intensity curves.

* :mod:`.readers`  camera records (TIFF stacks and sequences, PNG/JPEG sequences, video files,
  Photron MRAW/CIH) opened by well-kept libraries (tifffile, imageio, pyMRAW), streamed frame by
  frame;
* :mod:`.extract`  ``diffsph curve``: region of interest, dark frame, hot/dead pixels, background
  from pre-ignition frames, saturation, binning, time axis, the per-frame noise model, provenance;
* :mod:`.render`   ``diffsph render``: a synthetic camera looking at a reactive run's cloud;
* :mod:`.noise`    the camera's noise and digitisation model used by the renderer.

The readers and writers need the optional extra ``camera`` (``pip install "diffsph[camera]"``:
tifffile, imagecodecs, imageio, imageio-ffmpeg, pyMRAW); a format whose library is missing fails
with one line naming the extra. Nothing here is imported by ``import diffsph``.
"""
