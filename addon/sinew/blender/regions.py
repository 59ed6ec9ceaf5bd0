"""Regions and marks: the classification state saved in the .blend (scene.sinew)."""

import json

import bpy

# name, colour, opacity per voxel of its labels (the outer layers faint, air clear).
DEFAULT_REGIONS = (
    ("skin", (0.93, 0.72, 0.60), 0.03),
    ("fat", (0.95, 0.85, 0.40), 0.01),
    ("muscle", (0.80, 0.18, 0.14), 0.15),
    ("bone", (0.96, 0.94, 0.86), 0.6),
    ("vessel", (0.55, 0.10, 0.45), 0.3),
    ("air", (0.20, 0.45, 0.90), 0.0),
)
DEFAULT_OPACITY = {name: a for name, _, a in DEFAULT_REGIONS}


def _recolour(self, context):
    from . import label_object

    label_object.update_label_colours(context.scene)


class SinewRegion(bpy.types.PropertyGroup):
    # name comes from PropertyGroup; region ids are stable, never reused after removal.
    region_id: bpy.props.IntProperty(name="Region id", min=1, max=255)
    color: bpy.props.FloatVectorProperty(name="Colour", subtype="COLOR", size=3, min=0, max=1,
                                         default=(0.5, 0.5, 0.5), update=_recolour)
    opacity: bpy.props.FloatProperty(name="Opacity", default=0.15, min=0.0, max=1.0, update=_recolour,
                                     description="Opacity per voxel of this region in the label volume")


class SinewMark(bpy.types.PropertyGroup):
    region_id: bpy.props.IntProperty(name="Region id")
    pixel: bpy.props.FloatVectorProperty(name="Pixel", size=2, description="Where it was clicked, region pixels")
    camera_json: bpy.props.StringProperty(description="The view the mark was made in (session camera form)")
    rays_json: bpy.props.StringProperty(description="The mark's rays in the CT's world (mm)")
    transfer_function_json: bpy.props.StringProperty(description="The transfer function in force")
    anchor: bpy.props.FloatVectorProperty(name="Anchor", size=3, subtype="XYZ",
                                          description="Blender world point where the mark is drawn")


# The classification parameters of the scene, as the session file's `classification` names them.
CLASSIFICATION_KEYS = ("mode", "theta", "sigma", "srm_q", "srm_coarse_q", "brush_radius_px", "fill_unseeded")


class SinewClassifySettings(bpy.types.PropertyGroup):
    regions: bpy.props.CollectionProperty(type=SinewRegion)
    active_region_index: bpy.props.IntProperty(name="Active region", default=2,
                                               description="The region a click labels")
    next_region_id: bpy.props.IntProperty(default=1)
    marks: bpy.props.CollectionProperty(type=SinewMark)
    show_marks: bpy.props.BoolProperty(name="Show marks", default=True,
                                       update=lambda self, ctx: ctx.area and ctx.area.tag_redraw())
    mode: bpy.props.EnumProperty(name="Mode", default="multiclass", items=[
        ("multiclass", "Multiclass", "One harmonic function per region, clear-winner threshold"),
        ("paper", "Paper", "Scalar region index with the |f - j| < theta rule of the paper")])
    theta: bpy.props.FloatProperty(name="Theta", default=0.2, min=0.01, max=0.5)
    sigma: bpy.props.FloatProperty(name="Sigma", default=0.1, min=0.001, max=2.0, precision=3)
    srm_q: bpy.props.FloatProperty(name="Q", default=1024.0, min=1.0, max=65536.0,
                                   description="Statistical region merging: larger Q, finer regions")
    brush_radius_px: bpy.props.FloatProperty(name="Brush radius", default=3.0, min=0.0, max=50.0,
                                             subtype="PIXEL")
    srm_coarse_q: bpy.props.FloatProperty(
        name="Coarse Q", default=0.0, min=0.0, max=65536.0,
        description="When above 0, a second merging pass at this coarser Q lets unclassified regions join "
                    "a similar labeled neighbour (the rest stay unclassified); 128 suited an abdominal CT")
    fill_unseeded: bpy.props.BoolProperty(name="Fill unclassified", default=False,
                                              description="Give unseeded regions the most similar labeled neighbour")
    display: bpy.props.EnumProperty(name="Show", default="BOTH", items=[
        ("CT", "CT", "The CT only"), ("LABELS", "Labels", "The label volume only"),
        ("BOTH", "Both", "CT and labels")], update=lambda self, ctx: _apply_display(ctx.scene))
    last_report: bpy.props.StringProperty()


def _apply_display(scene):
    s = scene.sinew
    for obj in scene.objects:
        if obj.type != "VOLUME":
            continue
        if obj.sinew_ct.is_ct:
            obj.hide_viewport = obj.hide_render = s.display == "LABELS"
        elif obj.get("sinew_labels"):
            obj.hide_viewport = obj.hide_render = s.display == "CT"


def ensure_default_regions(scene):
    s = scene.sinew
    if len(s.regions):
        return
    for name, colour, opacity in DEFAULT_REGIONS:
        add_region(scene, name, colour, opacity)
    s.active_region_index = 2  # muscle


def add_region(scene, name, colour, opacity=None, region_id=None):
    s = scene.sinew
    r = s.regions.add()
    r.name = name
    r.region_id = region_id or max(s.next_region_id, 1)
    r.color = colour
    r.opacity = DEFAULT_OPACITY.get(name, 0.15) if opacity is None else opacity
    s.next_region_id = max(s.next_region_id, r.region_id + 1)
    return r


def active_region(scene):
    s = scene.sinew
    return s.regions[s.active_region_index] if 0 <= s.active_region_index < len(s.regions) else None


def region_by_id(scene, region_id):
    return next((r for r in scene.sinew.regions if r.region_id == region_id), None)


def mark_to_session(mark):
    """A mark in the session-file form (DESIGN 9, extended with its explicit rays)."""
    out = {"region": mark.region_id, "pixel": list(mark.pixel)}
    if mark.rays_json:
        out["rays"] = [{"origin": r[:3], "direction": r[3:]} for r in json.loads(mark.rays_json)]
    elif mark.camera_json:
        out["camera"] = json.loads(mark.camera_json)
    if mark.transfer_function_json:
        out["transfer_function"] = json.loads(mark.transfer_function_json)
    return out


CLASSES = (SinewRegion, SinewMark, SinewClassifySettings)


_register_classes, _unregister_classes = bpy.utils.register_classes_factory(CLASSES)


def register():
    _register_classes()
    bpy.types.Scene.sinew = bpy.props.PointerProperty(type=SinewClassifySettings)


def unregister():
    del bpy.types.Scene.sinew
    _unregister_classes()
