"""Settings saved in the .blend: what Sinew knows about a CT Volume object."""

import bpy

from ..presets import PRESETS


def _apply_preset(self, context):
    from ..transfer import resolve_spec
    from . import materials

    obj = self.id_data
    mat = obj.active_material
    if self.preset != "CUSTOM" and materials.ramp_node(mat):
        materials.set_transfer_function(mat, resolve_spec(self.preset))


def _preset_items(self, context):
    return [(k, v["label"], f"CT transfer function preset {k}") for k, v in PRESETS.items()] + [
        ("CUSTOM", "Custom", "The Color Ramp as edited by hand")]


class SinewCTSettings(bpy.types.PropertyGroup):
    is_ct: bpy.props.BoolProperty(name="Sinew CT", default=False)
    source: bpy.props.StringProperty(name="Source", subtype="FILE_PATH",
                                     description="The CT file this volume was imported from")
    dims: bpy.props.IntVectorProperty(name="Dimensions", size=3)
    spacing: bpy.props.FloatVectorProperty(name="Spacing", size=3, precision=4,
                                           description="Voxel spacing in the file's units (mm)")
    value_range: bpy.props.FloatVectorProperty(name="Value range", size=2)
    units: bpy.props.StringProperty(name="Units")
    preset: bpy.props.EnumProperty(name="Preset", items=_preset_items, update=_apply_preset,
                                   description="Transfer function preset: choosing one rewrites the window and the ramp")


def register():
    bpy.utils.register_class(SinewCTSettings)
    bpy.types.Object.sinew_ct = bpy.props.PointerProperty(type=SinewCTSettings)


def unregister():
    del bpy.types.Object.sinew_ct
    bpy.utils.unregister_class(SinewCTSettings)
