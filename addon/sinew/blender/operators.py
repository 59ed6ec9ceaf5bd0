"""Operators of the CT part: import a CT volume."""

import os

import bpy
from bpy_extras.io_utils import ImportHelper

from .. import SinewError
from ..presets import DEFAULT_PRESET, PRESETS
from ..transfer import SpecError
from . import ct_object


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

    def execute(self, context):
        path = self.filepath
        if not os.path.isfile(path) and os.path.isdir(os.path.dirname(path)) and not os.path.basename(path):
            path = os.path.dirname(path)  # a DICOM series folder
        try:
            obj = ct_object.import_ct(context, path, self.preset)
        except (SinewError, SpecError, OSError) as e:
            self.report({"ERROR"}, f"Sinew: cannot import: {e}")
            return {"CANCELLED"}
        for o in context.view_layer.objects:
            o.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        s = obj.sinew_ct
        self.report({"INFO"}, f"Sinew: imported {obj.name} {tuple(s.dims)} voxels, "
                              f"spacing {tuple(round(x, 3) for x in s.spacing)}")
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(SINEW_OT_import_ct.bl_idname, text="CT Volume (Sinew)")


CLASSES = (SINEW_OT_import_ct,)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
