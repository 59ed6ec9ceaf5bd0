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


# The muscle parameters a slicing plane carries, as the panel shows them (the session's
# `muscles` entry and `muscle_volume` name them the same, see docs/modeling.md).
MUSCLE_KEYS = ("stations", "fiber_count", "thickness", "fiber_extent", "tendon_mode", "tendon_fraction",
               "taper_radius", "upsample", "line_width_voxels")


def _slice_changed(settings, context):
    from . import modeling_ops  # the operators module imports this one

    plane = settings.id_data
    if plane.sinew_muscle.is_slicing_plane:
        try:
            modeling_ops.show_slice(context, plane)
        except modeling_ops.SinewError:
            plane.display_type = "WIRE"  # no classification to show: an outline


class SinewMuscleSettings(bpy.types.PropertyGroup):
    """On a slicing plane object: the muscle drawn on it, its contours and its volume."""

    is_slicing_plane: bpy.props.BoolProperty(name="Sinew slicing plane", default=False)
    muscle_name: bpy.props.StringProperty(name="Muscle", default="muscle")
    region_id: bpy.props.IntProperty(name="Region id", min=0, max=255,
                                     description="The region the muscle must stay in (penetration check)")
    contour_a: bpy.props.PointerProperty(type=bpy.types.Object, name="Contour A")
    contour_b: bpy.props.PointerProperty(type=bpy.types.Object, name="Contour B")
    volume_object: bpy.props.PointerProperty(type=bpy.types.Object, name="Muscle volume")
    fibers_object: bpy.props.PointerProperty(type=bpy.types.Object, name="Fiber preview")
    slice_source: bpy.props.EnumProperty(
        name="Show on plane", default="LABELS", update=lambda self, ctx: _slice_changed(self, ctx), items=[
            ("LABELS", "Labels", "The classification the plane cuts, in region colours"),
            ("CT", "CT", "The CT the plane cuts, under its transfer function"),
            ("NONE", "Nothing", "An outline only")])
    control_points: bpy.props.IntProperty(name="Control points", default=0, min=0, max=32,
                                          description="Per fitted contour; 0 picks from the stroke's length (4..10)")
    stations: bpy.props.IntProperty(name="Stations", default=128, min=4, max=2048,
                                    description="Cross-sections along the medial axis")
    fiber_count: bpy.props.IntProperty(name="Fibers", default=400, min=1, max=20000)
    thickness: bpy.props.FloatProperty(name="Thickness", default=1.0, min=0.05, max=5.0,
                                       description="Out-of-plane depth over in-plane half-width")
    fiber_extent: bpy.props.FloatProperty(name="Fiber extent", default=0.9, min=0.05, max=1.0,
                                          description="Fibers fill this share of the cross-section's radius")
    tendon_mode: bpy.props.EnumProperty(name="Tendon", default="rear", items=[
        ("rear", "Rear", "The last part of the fibers, at the strokes' end"),
        ("both", "Both ends", "That part at each end"),
        ("taper", "Taper", "Where the cross-section is thinner than the taper radius"),
        ("none", "None", "No tendon")])
    tendon_fraction: bpy.props.FloatProperty(name="Tendon fraction", default=0.15, min=0.0, max=0.9)
    taper_radius: bpy.props.FloatProperty(name="Taper radius (mm)", default=3.0, min=0.0, max=100.0)
    upsample: bpy.props.IntProperty(name="Upsample", default=1, min=1, max=4,
                                    description="Muscle volume voxels per CT voxel edge")
    line_width_voxels: bpy.props.FloatProperty(name="Fiber width (voxels)", default=7.0, min=1.0, max=31.0)


CLASSES = (SinewCTSettings, SinewMuscleSettings)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Object.sinew_ct = bpy.props.PointerProperty(type=SinewCTSettings)
    bpy.types.Object.sinew_muscle = bpy.props.PointerProperty(type=SinewMuscleSettings)


def unregister():
    del bpy.types.Object.sinew_muscle
    del bpy.types.Object.sinew_ct
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
