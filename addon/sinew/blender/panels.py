"""The sidebar tab "Sinew" in the 3D View, and the Sinew menu in the 3D View's View menu
(Blender 3.4's F3 search finds an operator only through a menu entry)."""

import json

import bpy

from . import collisions, materials
from .properties import CLASSIFICATION_KEYS, MUSCLE_KEYS
from .scene_queries import active_region, active_slicing_plane, find_ct, region_by_id


class SidebarPanel:
    """Panels of the 3D View sidebar tab "Sinew"."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Sinew"


def last_regions(scene):
    """The last Classify's report per region (name -> voxels, class model, ...); empty before."""
    return json.loads(scene.sinew.last_report or "{}").get("regions", {})


class SINEW_PT_volume(SidebarPanel, bpy.types.Panel):
    bl_idname = "SINEW_PT_volume"
    bl_label = "CT Volume"

    def draw(self, context):
        layout = self.layout
        layout.operator("sinew.import_ct", icon="IMPORT")
        obj = find_ct(context)  # hidden (Show: Labels or Context) the CT is not active, but still the one
        if obj is None:
            layout.label(text="Import a CT volume")
            return
        s = obj.sinew_ct
        col = layout.column(align=True)
        col.label(text=f"{obj.name}", icon="VOLUME_DATA")
        col.label(text="Dimensions: {} x {} x {}".format(*s.dims))
        col.label(text="Spacing: {:.3g} x {:.3g} x {:.3g} mm".format(*s.spacing))
        col.label(text="Values: {:.0f} .. {:.0f} {}".format(*s.value_range, s.units))
        layout.prop(s, "preset")
        mat = obj.active_material
        ramp = materials.ramp_node(mat)
        if ramp is None:
            return
        window = mat.node_tree.nodes[materials.WINDOW]
        row = layout.row(align=True)
        row.prop(window.inputs["From Min"], "default_value", text="Window low")
        row.prop(window.inputs["From Max"], "default_value", text="high")
        layout.template_color_ramp(ramp, "color_ramp", expand=True)


class SINEW_UL_regions(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        # The sidebar is narrow: the number key that picks the region while marking, the
        # colour and the mark count get fixed widths that fit them (split factors truncated
        # them at the default width), the name the rest; the opacity is edited below the list.
        n = sum(1 for m in context.scene.sinew.marks if m.region_id == item.region_id)
        row = layout.row(align=True)
        key = row.row()
        key.ui_units_x = 0.7
        key.label(text=f"{index + 1}" if index < 9 else "")
        colour = row.row()
        colour.ui_units_x = 1.0
        colour.prop(item, "color", text="")
        row.prop(item, "name", text="", emboss=False)
        count = row.row()
        count.ui_units_x = 1.0
        count.alignment = "RIGHT"
        count.label(text=f"{n}")


class SINEW_PT_classify(SidebarPanel, bpy.types.Panel):
    bl_idname = "SINEW_PT_classify"
    bl_label = "Classify"

    def draw(self, context):
        layout = self.layout
        s = context.scene.sinew
        if find_ct(context) is None:
            layout.label(text="Import a CT volume first")
            return
        layout.label(text="Key, region, marks:")
        row = layout.row()
        row.template_list("SINEW_UL_regions", "", s, "regions", s, "active_region_index")
        col = row.column(align=True)
        col.operator("sinew.region_add", icon="ADD", text="")
        col.operator("sinew.region_remove", icon="REMOVE", text="")
        if 0 <= s.active_region_index < len(s.regions):
            region = s.regions[s.active_region_index]
            layout.prop(region, "opacity", slider=True, text=f"{region.name} opacity")
            row = layout.row()
            row.label(text="In context:")
            row.prop(region, "context_style", text="")
        layout.operator("sinew.mark_points", icon="RESTRICT_SELECT_OFF")
        row = layout.row(align=True)
        row.operator("sinew.remove_last_mark", icon="BACK", text="Undo mark")
        row.operator("sinew.clear_marks", icon="TRASH", text="Clear")
        layout.prop(s, "show_marks")
        layout.label(text=f"{len(s.marks)} marks")
        layout.operator("sinew.classify", icon="PLAY")
        layout.grid_flow(columns=2, even_columns=True, align=True).prop(s, "display", expand=True)
        layout.prop(s, "show_confidence")
        regions = last_regions(context.scene)
        if regions:
            ct = find_ct(context)
            voxel_ml = (ct.sinew_ct.spacing[0] * ct.sinew_ct.spacing[1] * ct.sinew_ct.spacing[2]) / 1000.0
            box = layout.box()
            for name, r in regions.items():
                row = box.row()
                row.label(text=name)
                row.label(text=_count(r["voxels"]))
                row.label(text=_volume(r["voxels"] * voxel_ml))
        row = layout.row(align=True)
        row.operator("sinew.save_session", icon="EXPORT")
        row.operator("sinew.load_session", icon="IMPORT")


def _digits(x):
    """x >= 0 in three significant digits at most (rounded as printed)."""
    return f"{x:.0f}" if x >= 99.95 else f"{x:.1f}" if x >= 9.995 else f"{x:.2f}"


def _count(n):
    """Voxels in at most 5 characters, so three columns fit the default sidebar."""
    if n >= 999_500:
        return f"{_digits(n / 1e6)}M"
    return f"{_digits(n / 1e3)}k" if n >= 10_000 else str(n)


def _volume(ml):
    return f"{_digits(ml / 1000)} L" if ml >= 999.5 else f"{_digits(ml)} mL"


class SINEW_UL_marks(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        region = region_by_id(context.scene, item.region_id)
        row = layout.row(align=True)
        number = row.row()
        number.ui_units_x = 1.2
        number.label(text=f"{index + 1}")
        if region is None:
            row.label(text=f"region {item.region_id} (removed)")
            return
        colour = row.row()
        colour.ui_units_x = 1.0
        colour.prop(region, "color", text="")
        row.label(text=region.name)


class SINEW_PT_classify_marks(SidebarPanel, bpy.types.Panel):
    """Every mark, in the order made: the selected one is ringed in the viewport."""

    bl_idname = "SINEW_PT_classify_marks"
    bl_label = "Marks"
    bl_parent_id = "SINEW_PT_classify"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        s = context.scene.sinew
        layout = self.layout
        row = layout.row()
        row.template_list("SINEW_UL_marks", "", s, "marks", s, "active_mark_index", rows=4)
        row.column(align=True).operator("sinew.remove_mark", icon="REMOVE", text="")
        region = active_region(context.scene)
        layout.operator("sinew.set_mark_region", icon="BRUSH_DATA",
                        text=f"Make it {region.name}" if region else "Set region")


class SINEW_PT_classify_learned(SidebarPanel, bpy.types.Panel):
    """Each clicked region's class model from the last Classify: a wide spread says its clicks
    fell on several tissues."""

    bl_idname = "SINEW_PT_classify_learned"
    bl_label = "What each region learned"
    bl_parent_id = "SINEW_PT_classify"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        ct = find_ct(context)
        models = {name: r["class_model"] for name, r in last_regions(context.scene).items() if "class_model" in r}
        if ct is None or not models:
            self.layout.label(text="Classify (region graph) first")
            return
        col = self.layout.column(align=True)
        for name, m in models.items():
            row = col.row()
            row.label(text=name)
            row.label(text=f"{m['centre']:.0f} ± {m['spread']:.0f} {ct.sinew_ct.units}")


class SINEW_PT_classify_parameters(SidebarPanel, bpy.types.Panel):
    bl_idname = "SINEW_PT_classify_parameters"
    bl_label = "Parameters"
    bl_parent_id = "SINEW_PT_classify"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        s = context.scene.sinew
        for p in CLASSIFICATION_KEYS:
            self.layout.prop(s, p)


class SINEW_PT_model(SidebarPanel, bpy.types.Panel):
    bl_idname = "SINEW_PT_model"
    bl_label = "Model"

    def draw(self, context):
        layout = self.layout
        if find_ct(context) is None:
            layout.label(text="Import and classify a CT volume first")
            return
        layout.operator("sinew.pick_in_volume", icon="PIVOT_CURSOR")
        layout.operator("sinew.add_slicing_plane", icon="MESH_PLANE")
        layout.prop(context.scene.sinew, "show_slicing_planes")
        obj = active_slicing_plane(context)
        if obj is None:
            layout.label(text="Pick in volume on a muscle, then add a plane")
            return
        s = obj.sinew_muscle
        layout.label(text=obj.name, icon="MESH_PLANE")
        row = layout.row(align=True)
        row.prop(s, "slice_source", text="")
        row.operator("sinew.update_slice", text="", icon="FILE_REFRESH")
        layout.prop(s, "muscle_name")
        layout.prop(s, "control_points")
        layout.operator("sinew.align_view_to_plane", icon="VIEW_ORTHO")
        layout.operator("sinew.contours_from_strokes", icon="CURVE_NCURVE")
        layout.operator("sinew.edit_contour", icon="CURVE_BEZCURVE")
        col = layout.column(align=True)
        for key in MUSCLE_KEYS:
            if key != "thickness" or s.shape == "rotated":  # fitted sections take their depth from the CT
                col.prop(s, key)
        row = layout.row(align=True)
        if s.shape == "fitted":  # only the walls refuse a fitted muscle; allowing one takes it off them
            row.label(text="Walls: " + (", ".join(map(str, collisions.wall_regions(obj, context.scene))) or "none"))
        else:
            row.label(text="Allowed: " + ", ".join(collisions.allowed_regions(obj, context.scene)))
        row.operator_menu_enum("sinew.toggle_allowed_region", "region", text="", icon="DOWNARROW_HLT")
        layout.operator("sinew.build_muscle", icon="PLAY")
        found = collisions.collisions(obj)
        if found:
            box = layout.box()
            box.label(text="Refused: it collides", icon="ERROR")
            box.label(text=collisions.summary(context.scene, found))
            row = box.row(align=True)
            row.operator("sinew.build_muscle", text="Shrink to fit").on_collision = "SHRINK"
            row.operator("sinew.build_muscle", text="Build anyway").on_collision = "REPORT"
        row = layout.row(align=True)
        row.operator("sinew.clone_muscle", icon="DUPLICATE")
        row.operator("sinew.delete_muscle", icon="TRASH")


class SINEW_PT_render(SidebarPanel, bpy.types.Panel):
    bl_idname = "SINEW_PT_render"
    bl_label = "Render"

    def draw(self, context):
        layout = self.layout
        s = context.scene.sinew
        row = layout.row(align=True)
        row.prop(s, "render_template", text="")
        row.prop(s, "render_quality", text="")
        row = layout.row()
        row.operator_context = "EXEC_DEFAULT"  # chosen above: no dialog (F3 asks)
        op = row.operator("sinew.apply_template", icon="SCENE")
        op.template, op.quality = s.render_template, s.render_quality
        cameras = sorted((o for o in context.scene.objects if o.get("sinew_camera")), key=lambda o: o.name)
        if cameras:
            row = layout.row(align=True)
            for cam in cameras:
                role = cam["sinew_camera"]
                row.operator("sinew.template_camera", text=role, icon="VIEW_CAMERA",
                             depress=context.scene.camera == cam).role = role
        layout.operator("sinew.select_key_light", icon="LIGHT_SUN")
        if any(o.get("sinew_turntable") for o in context.scene.objects):
            layout.label(text=f"{context.scene.frame_end} frames: Ctrl F12", icon="RENDER_ANIMATION")


class SINEW_MT_view3d(bpy.types.Menu):
    """Every Sinew operator of the 3D view, so F3 finds them (View > Sinew)"""

    bl_idname = "SINEW_MT_view3d"
    bl_label = "Sinew"

    def draw(self, context):
        layout = self.layout
        layout.operator("sinew.import_ct", icon="IMPORT")
        layout.operator("sinew.load_session")
        layout.operator("sinew.save_session")
        layout.separator()
        layout.operator("sinew.mark_points")
        layout.operator("sinew.remove_last_mark")
        layout.operator("sinew.remove_mark")
        layout.operator("sinew.set_mark_region")
        layout.operator("sinew.clear_marks")
        layout.operator("sinew.classify")
        layout.separator()
        layout.operator("sinew.pick_in_volume", icon="PIVOT_CURSOR")
        layout.operator("sinew.add_slicing_plane")
        layout.operator("sinew.update_slice")
        layout.operator("sinew.align_view_to_plane")
        layout.prop(context.scene.sinew, "show_slicing_planes")
        layout.operator("sinew.contours_from_strokes")
        layout.operator("sinew.edit_contour")
        layout.operator("sinew.build_muscle")
        layout.operator("sinew.clone_muscle")
        layout.operator("sinew.delete_muscle")
        layout.separator()
        layout.operator("sinew.apply_template", icon="SCENE")
        layout.operator("sinew.select_key_light", icon="LIGHT_SUN")
        layout.separator()
        layout.operator("sinew.export")


def menu_view(self, context):
    self.layout.separator()
    self.layout.menu(SINEW_MT_view3d.bl_idname)


CLASSES = (SINEW_MT_view3d, SINEW_PT_volume, SINEW_UL_regions, SINEW_UL_marks, SINEW_PT_classify,
           SINEW_PT_classify_marks, SINEW_PT_classify_learned, SINEW_PT_classify_parameters,
           SINEW_PT_model, SINEW_PT_render)
MENUS = ((bpy.types.VIEW3D_MT_view, menu_view),)
