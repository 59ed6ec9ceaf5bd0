"""Save the interactive state as a session file, and load one back (DESIGN 9)."""

import bpy
from bpy_extras.io_utils import ExportHelper, ImportHelper

from .. import io
from ..session import load_session
from .reporting import reported
from .scene_queries import require_ct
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
    """Load a session file: its CT, transfer function, regions, marks and parameters"""

    bl_idname = "sinew.load_session"
    bl_label = "Load session"
    bl_options = {"REGISTER", "UNDO"}
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    @reported("cannot load the session")
    def execute(self, context):
        session, base = load_session(self.filepath)
        ct = session_into_scene(context, session, base)
        context.view_layer.objects.active = ct
        self.report({"INFO"}, f"Sinew: loaded {len(context.scene.sinew.marks)} marks")
        return {"FINISHED"}


CLASSES = (SINEW_OT_save_session, SINEW_OT_load_session)
