"""The 3D viewport under the mouse, for Sinew's modal operators (marking, contour editing)."""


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
