"""A small harness for tests of the real Blender UI under Xvfb.

A test module defines generator functions `test_*(ctx)` that drive the UI and `yield` a
delay in seconds between steps (so Blender can redraw and handle simulated events). Run:
  xvfb-run -a -s "-screen 0 1280x800x24" blender --factory-startup --enable-event-simulate \
      --python tests/ui/test_x.py -- --junitxml=report.xml
Each test's result goes into the JUnit report; Blender exits non-zero when one failed."""
import os
import sys
import time
import traceback
import xml.etree.ElementTree as ET

import bpy

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# The package staged in the build tree (./run sets SINEW_ADDON_DIR to $BUILD/addon).
ADDON_DIR = os.environ.get("SINEW_ADDON_DIR") or os.path.join(ROOT, "build", "addon")
sys.path.insert(0, ADDON_DIR)
SCREENSHOTS = os.path.join(os.path.dirname(ADDON_DIR), "screenshots")
DEMO_CT = os.path.join(ROOT, "data", "demo", "vhf_leg_right_1mm.nhdr")


def labeled_phantom(import_ct):
    """The phantom of tests/blender (bone r < 4, muscle 4..10, fat 10..13 mm about the axis
    x = 120, y = 215 mm): written as an NRRD, imported by `import_ct(path)` (as the test's user
    does), its exact labels shown as the classification's result. Returns the CT object."""
    import numpy as np
    import tempfile

    import sinew
    from sinew.blender import label_object

    z, y, x = np.mgrid[0:60, 0:30, 0:40]
    r = np.hypot(x - 20, y - 15)
    hu = np.full((60, 30, 40), -1024.0, dtype=np.float32)
    hu[r < 13], hu[r < 10], hu[r < 4] = -100, 50, 1200
    A = np.eye(4)
    A[:3, 3] = [100, 200, 300]
    path = os.path.join(tempfile.mkdtemp(), "phantom.nrrd")
    sinew.write_nrrd(path, sinew.Volume(hu, A, "HU"))
    import_ct(path)
    ct = bpy.context.active_object
    ids = {r.name: r.region_id for r in bpy.context.scene.sinew.regions}
    lab = np.select([r < 4, r < 10, r < 13], [ids["bone"], ids["muscle"], ids["fat"]], ids["air"])
    label_object.show_labels(bpy.context, ct, sinew.Volume(lab.astype(np.float32), A, ""), "[]")
    return ct


def _args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    junit = next((a.split("=", 1)[1] for a in argv if a.startswith("--junitxml=")), None)
    return junit


def view3d(window=None):
    """(window, area, region) of the largest 3D viewport."""
    window = window or bpy.context.window_manager.windows[0]
    areas = [a for a in window.screen.areas if a.type == "VIEW_3D"]
    area = max(areas, key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    return window, area, region


def open_sidebar_tab(area, tab, tabs=("Item", "Tool", "View", "Sinew")):
    """Blender 3.4 has no API for the sidebar's active tab: click it as a user would. The
    tabs stand in a strip at the sidebar's right edge, about 46 px apart from the top."""
    window = bpy.context.window_manager.windows[0]
    ui = next(r for r in area.regions if r.type == "UI")
    scale = bpy.context.preferences.system.ui_scale
    x = ui.x + ui.width - int(10 * scale)
    y = ui.y + ui.height - int((24 + 46 * tabs.index(tab)) * scale)
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    yield 0.2
    window.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    window.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    yield 0.4


def key(window, region, key_type, ctrl=False, shift=False):
    """A key stroke with the mouse over `region`, modifiers held as a user holds them."""
    x, y = region.x + region.width // 2, region.y + region.height // 2
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    mods = [m for m, on in (("LEFT_CTRL", ctrl), ("LEFT_SHIFT", shift)) if on]
    for m in mods:
        window.event_simulate(type=m, value="PRESS", x=x, y=y)
    window.event_simulate(type=key_type, value="PRESS", x=x, y=y, ctrl=ctrl, shift=shift)
    window.event_simulate(type=key_type, value="RELEASE", x=x, y=y, ctrl=ctrl, shift=shift)
    for m in reversed(mods):
        window.event_simulate(type=m, value="RELEASE", x=x, y=y)
    yield 0.2


def f3(window, region, text):
    """F3, the words typed, Enter: what a user does to run an operator by name."""
    yield from key(window, region, "F3")
    yield 0.5
    x, y = region.x + region.width // 2, region.y + region.height // 2
    for ch in text:
        kind = "SPACE" if ch == " " else ch.upper()
        window.event_simulate(type=kind, value="PRESS", unicode=ch, x=x, y=y)
        window.event_simulate(type=kind, value="RELEASE", x=x, y=y)
        yield 0.05
    yield 0.5
    screenshot(f"ui_f3_{text.replace(' ', '_')}.png")
    window.event_simulate(type="RET", value="PRESS", x=x, y=y)
    window.event_simulate(type="RET", value="RELEASE", x=x, y=y)
    yield 0.5


def screenshot(name):
    os.makedirs(SCREENSHOTS, exist_ok=True)
    path = os.path.join(SCREENSHOTS, name)
    window, area, region = view3d()
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.screen.screenshot(filepath=path)
    return path


def pixels(path):
    """The RGB pixels of a PNG (a screenshot), row 0 at the bottom as window pixels count."""
    import numpy as np

    img = bpy.data.images.load(path)
    w, h = img.size
    px = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, 4)[..., :3]
    bpy.data.images.remove(img)
    return px


def run(module_globals, timeout_s=300):
    tests = [(n, f) for n, f in module_globals.items() if n.startswith("test_") and callable(f)]
    results = []
    start = time.time()

    def driver():
        # The factory splash screen eats the first events: dismiss it with Esc.
        window = bpy.context.window_manager.windows[0]
        window.event_simulate(type="ESC", value="PRESS", x=window.width // 2, y=10)
        window.event_simulate(type="ESC", value="RELEASE", x=window.width // 2, y=10)
        yield 0.5
        for name, fn in tests:
            t0 = time.time()
            try:
                for delay in fn() or ():
                    if time.time() - start > timeout_s:
                        raise TimeoutError(f"UI tests took over {timeout_s} s")
                    yield delay
                results.append((name, time.time() - t0, None))
                print(f"UI test {name}: passed")
            except Exception:
                results.append((name, time.time() - t0, traceback.format_exc()))
                print(f"UI test {name}: FAILED\n{traceback.format_exc()}")
        finish()

    def finish():
        junit = _args()
        failed = sum(1 for r in results if r[2])
        if junit:
            suite = ET.Element("testsuite", name=module_globals.get("__name__", "ui"),
                               tests=str(len(results)), failures=str(failed))
            for name, secs, err in results:
                case = ET.SubElement(suite, "testcase", classname="ui", name=name, time=f"{secs:.2f}")
                if err:
                    ET.SubElement(case, "failure", message=err.splitlines()[-1]).text = err
            ET.ElementTree(suite).write(junit)
        print(f"ui: {len(results) - failed} passed, {failed} failed")
        sys.stdout.flush()
        os._exit(1 if failed or not results else 0)

    gen = driver()
    bpy.context.preferences.view.show_splash = False

    def step():
        try:
            return float(next(gen))
        except StopIteration:
            return None

    bpy.app.timers.register(step, first_interval=1.0)
