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
    BSplineCurve,
    Classification,
    Contour,
    FiberBundle,
    FitSettings,
    MuscleShape,
    MuscleSpec,
    MuscleVolume,
    PenetrationResult,
    ShrinkResult,
    RegionContext,
    SlicingPlane,
    TendonSettings,
    TransferFunction,
    Volume,
    build_fibers,
    build_shape,
    camera_rays,
    check_inside_volume,
    check_muscle_penetration,
    check_penetration,
    fit_contour,
    harmonic_classify,
    mark_muscle,
    index_rays_to_world,
    muscle_from_strokes,
    muscle_surface,
    read_dicom_series,
    read_metaimage,
    read_nifti,
    read_nrrd,
    read_raw,
    read_slc,
    read_vdb,
    read_volume,
    region_context,
    region_merging,
    region_partition,
    sample_plane,
    sample_ray,
    shrink_to_fit,
    surface_isovalue,
    surface_normals,
    surface_offset,
    upsampled_space,
    voxelize_fibers,
    write_muscle_vdb,
    write_nrrd,
    write_vdb,
)

from .errors import CollisionError, FileError, SessionError, SinewError, SpecError  # noqa: E402,F401

__version__ = ".".join(map(str, bl_info["version"]))


def register():
    from . import blender

    blender.register()


def unregister():
    from . import blender

    blender.unregister()
