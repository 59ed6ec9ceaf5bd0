"""What the scene holds of Sinew's: the CT, its slicing planes, its regions. Read-only
helpers every other module (operators and panels alike) asks."""

from ..errors import SinewError


def active_ct(context):
    obj = context.active_object
    return obj if obj is not None and obj.type == "VOLUME" and obj.sinew_ct.is_ct else None


def find_ct(context):
    """The active CT volume, else the first one in the scene."""
    return active_ct(context) or next(
        (o for o in context.scene.objects if o.type == "VOLUME" and o.sinew_ct.is_ct), None)


def require_ct(context):
    """find_ct, or SinewError when the scene has no CT."""
    ct = find_ct(context)
    if ct is None:
        raise SinewError("no CT volume in the scene (File > Import > CT Volume (Sinew))")
    return ct


def is_sinew_volume(obj):
    return obj.type == "VOLUME" and bool(obj.sinew_ct.is_ct or obj.get("sinew_labels") or obj.get("sinew_confidence")
                                        or obj.get("sinew_muscles"))


def slicing_planes(scene):
    return [o for o in scene.objects if o.sinew_muscle.is_slicing_plane]


def active_slicing_plane(context):
    """The slicing plane being worked on: the active object, the plane of the active contour,
    a selected plane, else the scene's only one."""
    def plane(o):
        return o if o is not None and o.sinew_muscle.is_slicing_plane else None

    obj = context.active_object
    found = plane(obj) or (plane(obj.parent) if obj is not None else None)
    found = found or next((o for o in context.selected_objects if plane(o)), None)
    if found is None:
        planes = slicing_planes(context.scene)
        found = planes[0] if len(planes) == 1 else None
    return found


def require_plane(context):
    """(slicing plane, CT) the Model operators work on; SinewError naming what is missing."""
    plane_obj = active_slicing_plane(context)
    if plane_obj is None:
        raise SinewError("select a slicing plane (add one from the Model panel)")
    return plane_obj, require_ct(context)


def region_ids(scene):
    """Region name -> id."""
    return {r.name: r.region_id for r in scene.sinew.regions}


def region_by_id(scene, region_id):
    return next((r for r in scene.sinew.regions if r.region_id == region_id), None)


def active_region(scene):
    s = scene.sinew
    return s.regions[s.active_region_index] if 0 <= s.active_region_index < len(s.regions) else None
