"""File > Import > CT Volume (Sinew): a CT file or DICOM folder as a shaded Volume object."""

import os

import bpy
from bpy_extras.io_utils import ImportHelper

from ..presets import DEFAULT_PRESET, PRESETS
from . import ct_object, render
from .reporting import reported


class SINEW_OT_import_ct(bpy.types.Operator, ImportHelper):
    """Import a CT volume (NRRD, MetaImage, NIfTI, VTK SLC, DICOM folder, VDB) as a shaded Volume object"""

    bl_idname = "sinew.import_ct"
    bl_label = "CT Volume (Sinew)"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: bpy.props.StringProperty(
        default="*.nrrd;*.nhdr;*.mhd;*.mha;*.nii;*.nii.gz;*.slc;*.vdb;*.dcm", options={"HIDDEN"})
    preset: bpy.props.EnumProperty(
        name="Transfer function",
        items=[(k, v["label"], "") for k, v in PRESETS.items()],
        default=DEFAULT_PRESET)

    @reported("cannot import")
    def execute(self, context):
        path = self.filepath
        if not os.path.isfile(path) and os.path.isdir(os.path.dirname(path)) and not os.path.basename(path):
            path = os.path.dirname(path)  # a DICOM series folder
        obj = ct_object.import_ct(context, path, self.preset)
        for o in context.view_layer.objects:
            o.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        ct_object.frame_in_views(context, obj)
        render.ensure_camera_on(context.scene, obj)
        s = obj.sinew_ct
        self.report({"INFO"}, f"Sinew: imported {obj.name} {tuple(s.dims)} voxels, "
                              f"spacing {tuple(round(x, 3) for x in s.spacing)}")
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(SINEW_OT_import_ct.bl_idname, text="CT Volume (Sinew)")


CLASSES = (SINEW_OT_import_ct,)
MENUS = ((bpy.types.TOPBAR_MT_file_import, menu_import),)
