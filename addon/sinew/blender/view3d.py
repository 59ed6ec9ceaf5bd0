"""The 3D viewport under the mouse and the feedback of Sinew's modal operators (marking,
picking, contour editing)."""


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
