"""The region list of the scene (scene.sinew.regions): its defaults and additions."""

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


def ensure_default_regions(scene):
    s = scene.sinew
    if len(s.regions):
        return
    for name, colour, opacity in DEFAULT_REGIONS:
        add_region(scene, name, colour, opacity)
    s.active_region_index = 2  # muscle


def add_region(scene, name, colour, opacity=None, region_id=None):
    """Appends a region; ids are stable, never reused after a removal."""
    s = scene.sinew
    r = s.regions.add()
    r.name = name
    r.region_id = region_id or max(s.next_region_id, 1)
    r.color = colour
    r.opacity = DEFAULT_OPACITY.get(name, 0.15) if opacity is None else opacity
    s.next_region_id = max(s.next_region_id, r.region_id + 1)
    return r


def apply_display(scene):
    """Shows the CT, the labels, both or the context, as the Classify panel's Show buttons say."""
    s = scene.sinew
    for obj in scene.objects:
        if obj.type != "VOLUME":
            continue
        if obj.sinew_ct.is_ct:
            obj.hide_viewport = obj.hide_render = s.display not in ("CT", "BOTH")
        elif obj.get("sinew_labels"):
            obj.hide_viewport = obj.hide_render = s.display not in ("LABELS", "BOTH")
        elif obj.get("sinew_context"):
            obj.hide_viewport = obj.hide_render = s.display != "CONTEXT"
