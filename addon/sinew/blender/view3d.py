"""The 3D viewport under the mouse, the feedback of Sinew's modal operators (marking,
picking, contour editing) and the overlays Sinew draws in every 3D view."""

import bpy


class Overlay:
    """A callback drawing in every 3D view (`kind` POST_VIEW: world coordinates, POST_PIXEL:
    region pixels), added when the add-on registers and removed when it unregisters; none in
    background mode."""

    def __init__(self, draw, kind="POST_VIEW"):
        self.draw, self.kind, self.handle = draw, kind, None

    def add(self):
        if not bpy.app.background and self.handle is None:
            self.handle = bpy.types.SpaceView3D.draw_handler_add(self.draw, (), "WINDOW", self.kind)

    def remove(self):
        if self.handle is not None:
            bpy.types.SpaceView3D.draw_handler_remove(self.handle, "WINDOW")
            self.handle = None


def viewport_under_mouse(context, event):
    """(area, region, region_3d) of the 3D viewport under the mouse (window pixels), or None
    where the mouse is over something else (a sidebar or header overlapping the viewport
    included). Not context.region: started from the panel's button, that is the sidebar."""
    mx, my = event.mouse_x, event.mouse_y

    def inside(r):
        return r.width > 1 and r.height > 1 and r.x <= mx < r.x + r.width and r.y <= my < r.y + r.height

    for area in context.window.screen.areas:
        if area.type != "VIEW_3D" or not inside(area):
            continue
        if any(r.type != "WINDOW" and inside(r) for r in area.regions):
            return None
        for r in area.regions:  # quad view: four WINDOW regions
            if r.type == "WINDOW" and inside(r) and r.data is not None:
                return area, r, r.data
    return None


def show_feedback(context, text, area=None):
    """A modal tool's help and refusals: `text` in the status bar and, where given, in the
    header of `area` (the 3D view just clicked, where the user looks: Blender's report in the
    status bar is hidden while the help stands there). None clears both."""
    if context.workspace is not None:
        context.workspace.status_text_set(text)
    if context.window is None:
        return
    for a in context.window.screen.areas:
        if a.type == "VIEW_3D":
            a.header_text_set(text if a == area else None)
