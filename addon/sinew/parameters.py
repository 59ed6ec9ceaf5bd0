"""Every default parameter, read from the native parameter structs, their one source: the
session runner, the Python API and the Blender properties all take their defaults from here.

- ``CLASSIFICATION``: the session's ``classification`` keys (mode, theta, sigma, srm_q,
  srm_coarse_q, fill_unseeded, brush_radius_px).
- ``MUSCLE``: a ``muscles`` entry's keys (stations, fiber_count, shape, fit {reach, tolerance,
  smooth}, thickness, fiber_extent, control_points, tendon {mode, fraction, taper_radius}).
- ``MUSCLE_VOLUME``: the ``muscle_volume`` keys (upsample, line_width_voxels, sigma_voxels,
  threads).
"""

from ._native import classification_defaults, muscle_defaults

CLASSIFICATION = classification_defaults()
MUSCLE, MUSCLE_VOLUME = muscle_defaults()
