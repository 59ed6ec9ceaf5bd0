"""Save the interactive state as a session file, and load one back (DESIGN 9)."""

import bpy
from bpy_extras.io_utils import ExportHelper, ImportHelper

from .. import io
from ..errors import SinewError
from ..session import load_session
from . import ct_object, render
from .reporting import reported
from .scene_queries import require_ct, slicing_planes
from .session_io import scene_to_session, session_into_scene


class SINEW_OT_save_session(bpy.types.Operator, ExportHelper):
    """Save the CT, transfer function, regions, marks and parameters as a session file"""

    bl_idname = "sinew.save_session"
    bl_label = "Save session"
    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    @reported("session not saved")
    def execute(self, context):
        io.write_json(self.filepath, scene_to_session(context.scene, require_ct(context)))
        self.report({"INFO"}, f"Sinew: session saved to {self.filepath}")
        return {"FINISHED"}


class SINEW_OT_load_session(bpy.types.Operator, ImportHelper):
    """Load a session file: its CT, transfer function, regions, marks, parameters and muscles (replacing the scene's slicing planes only when asked)"""

    bl_idname = "sinew.load_session"
    bl_label = "Load session"
    bl_options = {"REGISTER", "UNDO"}
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})
    replace_muscles: bpy.props.BoolProperty(
        name="Replace slicing planes", default=False,
        description="The session's muscles replace the scene's slicing planes, their contours and muscles")

    def draw(self, context):
        planes = slicing_planes(context.scene)
        if planes:
            self.layout.label(text=f"The scene has {len(planes)} slicing plane{'s' if len(planes) > 1 else ''}:",
                              icon="ERROR")
            self.layout.prop(self, "replace_muscles")

    @reported("cannot load the session")
    def execute(self, context):
        session, base = load_session(self.filepath)
        planes = slicing_planes(context.scene)
        if "muscles" in session and planes and not self.replace_muscles:
            names = ", ".join(o.sinew_muscle.muscle_name for o in planes)
            raise SinewError(f"{self.filepath} has muscles that would replace the scene's slicing planes ({names}): "
                             f"tick 'Replace slicing planes' in the file browser, or save them first")
        before = set(bpy.data.objects)
        ct = session_into_scene(context, session, base)
        context.view_layer.objects.active = ct
        if ct not in before:  # imported by the session: framed as File > Import frames it
            for o in context.view_layer.objects:
                o.select_set(False)
            ct.select_set(True)
            ct_object.frame_in_views(context, ct)
            render.ensure_camera_on(context.scene, ct)
        self.report({"INFO"}, f"Sinew: loaded {len(context.scene.sinew.marks)} marks")
        return {"FINISHED"}


CLASSES = (SINEW_OT_save_session, SINEW_OT_load_session)
