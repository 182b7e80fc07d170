"""Laser vision system (lvs): distance and angle to a wall from two laser dots.

Library entry points:

* :func:`lvs.config.load_config` -- configuration and calibration files;
* :class:`lvs.measure.Measurer` -- frame -> :class:`lvs.measure.Measurement`;
* :func:`lvs.render.render` -- synthetic frames with ground truth;
* :func:`lvs.control.to_step_inputs` -- measurement -> controller inputs.
"""

import os as _os

# OpenCV's own decode limit (read once, when cv2 is loaded) set to lvs's pixel limit: a format
# whose header lvs.frames does not parse is refused by the decoder before it allocates.
_os.environ.setdefault("OPENCV_IO_MAX_IMAGE_PIXELS", _os.environ.get("LVS_MAX_PIXELS", "40000000"))

__version__ = "0.1.0"

__all__ = ["__version__"]
