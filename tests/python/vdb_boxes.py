"""Where a VDB grid's voxels lie, read by an independent reader (Debian's pyopenvdb): shared by
the export tests of tests/python and tests/blender."""
import numpy as np
import pyopenvdb


def grid_box(path, grid):
    """The world box of a grid's active voxels (centres), and its voxel size."""
    g = pyopenvdb.read(str(path), grid)
    lo, hi = g.evalActiveVoxelBoundingBox()
    corners = np.array([g.transform.indexToWorld((x, y, z)) for x in (lo[0], hi[0])
                        for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return corners.min(axis=0), corners.max(axis=0), g.transform.voxelSize()[0]
