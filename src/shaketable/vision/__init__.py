"""Camera displacement by image processing (docs/vision.md).

render.py   frames of the mark on the table: exact area coverage, motion blur, lighting, noise
track.py    the mark's centre: the paper's column/row method and a sub-pixel centroid
calibrate.py  mm/px from the mark's known size
channel.py  RenderedCamera, the loop's CameraChannel that renders and measures each frame
video.py    video files: read, write (FFV1), render a displacement history, measure a video

The submodules are imported on use (``from shaketable.vision.track import measure_subpixel``),
so importing the package does not load OpenCV or compile Numba kernels.
"""

import os

from shaketable import _numba_cache  # noqa: F401  (sets the cache folder before any kernel)

# OpenCV and FFmpeg inside it print their own complaints ("moov atom not found", "Failed to
# initialize VideoWriter") on stderr before the command's error line, which says what failed;
# silenced before OpenCV loads (a value the user set is kept, for debugging a codec).
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
os.environ.setdefault("OPENCV_LOG_LEVEL", "SILENT")
