"""The experiment's line-scan, imitated in OpenCV.

* :mod:`coilbench.linescan.raster` -- cheap OpenCV rasteriser of rod centrelines into top-view frames,
  belt texture / uneven lighting / noise, and frames to a video file (mp4v, MJPG, FFV1).
* :mod:`coilbench.linescan.extract` -- one column per frame stacked into a space-time image, and the
  trace y(x) in metres in the belt frame recovered from it.
"""
