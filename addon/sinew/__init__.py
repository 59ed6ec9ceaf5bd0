"""Sinew: context-aware volume modeling of skeletal muscles.

One package serves two uses: a plain Python API (``import sinew`` in python3, no Blender
needed) and the Blender add-on (``register``/``unregister``, loaded only inside Blender).
"""

bl_info = {
    "name": "Sinew",
    "author": "Sinew developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > Sinew; File > Import > CT Volume (Sinew)",
    "description": "Classify CT volumes by labeled points and model skeletal muscles as fiber bundles",
    "category": "Import-Export",
}

from ._native import (  # noqa: E402,F401  (re-exported API)
    Classification,
    FileError,
    SinewError,
    TransferFunction,
    Volume,
    camera_rays,
    harmonic_classify,
    index_rays_to_world,
    read_dicom_series,
    read_metaimage,
    read_nifti,
    read_nrrd,
    read_raw,
    read_slc,
    read_vdb,
    read_volume,
    region_merging,
    sample_ray,
    write_nrrd,
    write_vdb,
)

__version__ = ".".join(map(str, bl_info["version"]))


def register():
    from . import blender

    blender.register()


def unregister():
    from . import blender

    blender.unregister()
