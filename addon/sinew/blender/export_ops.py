"""File > Export > Sinew: the scene's CT, label volume and muscles as files other tools open
(docs/user-guide.md): the VDBs always, and on request the muscle surfaces, the fiber curves
and the label map, in millimetres or metres. The headless twin of a session's `output`
(`units`, `export`): the scene becomes a session and runs through sinew.session."""

import bpy

from .. import exports, io
from ..session import run_session
from . import muscle_object
from .reporting import reported
from .scene_queries import require_ct
from .session_io import scene_to_session


def export_scene(context, ct_obj, folder, units=io.DEFAULT_UNITS, kinds=exports.KINDS, add_objects=False):
    """Writes the scene's exports into `folder`; returns (report, kinds left out because the
    scene has nothing for them). add_objects: the exported surfaces as mesh objects and the
    fibers as curve objects that render."""
    session = scene_to_session(context.scene, ct_obj)
    has = {"meshes": bool(session.get("muscles")), "fibers": bool(session.get("muscles")),
           "label_map": bool(session.get("marks"))}
    session["output"] = {"dir": folder, "units": units, "export": [k for k in kinds if has[k]]}
    report, *_ = run_session(session, folder, folder, log=lambda *_: None)
    if add_objects:
        muscle_object.add_exported_objects(context, ct_obj, report["outputs"], session)
    return report, [k for k in kinds if not has[k]]


class SINEW_OT_export(bpy.types.Operator):
    """Export the CT, label volume and muscles for other tools: VDBs, and muscle surfaces (OBJ, PLY), fiber curves (OBJ, VTK, USD) and the label map (NIfTI, NRRD) on request"""

    bl_idname = "sinew.export"
    bl_label = "Sinew"
    bl_options = {"REGISTER", "UNDO"}

    directory: bpy.props.StringProperty(name="Folder", subtype="DIR_PATH")
    filter_folder: bpy.props.BoolProperty(default=True, options={"HIDDEN"})
    units: bpy.props.EnumProperty(
        name="Units",
        items=[("mm", "Millimetres", "The CT's own units, as medical tools and ParaView expect"),
               ("m", "Metres", "One unit a metre, as Houdini and Blender scenes expect (transforms scaled)")],
        default=io.DEFAULT_UNITS)
    meshes: bpy.props.BoolProperty(name="Muscle surfaces", description="OBJ and PLY per muscle and tendon",
                                   default=True)
    fibers: bpy.props.BoolProperty(name="Fiber curves", description="OBJ polylines, legacy VTK, ASCII USD",
                                   default=True)
    label_map: bpy.props.BoolProperty(name="Label map", description="NIfTI and NRRD with a colour table (3D Slicer)",
                                      default=True)
    add_objects: bpy.props.BoolProperty(
        name="Add to scene", description="The muscle surfaces as mesh objects, the fibers as curve objects that render",
        default=False)

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    @reported("cannot export")
    def execute(self, context):
        ct = require_ct(context)
        folder = bpy.path.abspath(self.directory) if self.directory else ""
        if not folder:
            raise ValueError("choose a folder to export into")
        kinds = [k for k in exports.KINDS if getattr(self, k)]
        report, left_out = export_scene(context, ct, folder, self.units, kinds, self.add_objects)
        if left_out:
            self.report({"WARNING"}, f"Sinew: nothing to export as {', '.join(left_out)} "
                                     "(classify for a label map, build a muscle for surfaces and fibers)")
        self.report({"INFO"}, f"Sinew: exported {len(report['outputs'])} files into {folder}")
        return {"FINISHED"}


def menu_export(self, context):
    self.layout.operator(SINEW_OT_export.bl_idname, text="Sinew (VDB, meshes, fibers, label map)")


CLASSES = (SINEW_OT_export,)
MENUS = ((bpy.types.TOPBAR_MT_file_export, menu_export),)
