"""CT transfer-function presets (Hounsfield units), so a newcomer sees anatomy at once.

Each preset is the session-file form of a transfer function (DESIGN section 3): a window
[low, high] in HU, the Color Ramp interpolation, and stops (t, r, g, b, a) with t in [0, 1]
across the window and alpha the opacity per voxel.
"""

CT_WINDOW = (-1024.0, 1500.0)


def _preset(label, points):
    """A LINEAR preset over CT_WINDOW from stops given at HU values (hu, r, g, b, a), placed at
    their normalised position in the window."""
    lo, hi = CT_WINDOW
    return {"label": label, "window": list(CT_WINDOW), "interpolation": "LINEAR",
            "stops": [[(hu - lo) / (hi - lo), r, g, b, a] for hu, r, g, b, a in points]}


SKIN = (0.93, 0.72, 0.60)
FAT = (0.95, 0.85, 0.45)
MUSCLE = (0.80, 0.18, 0.14)
BONE = (0.96, 0.94, 0.86)
AIR = (0.20, 0.45, 0.90)

PRESETS = {
    # The body surface: everything denser than about -300 HU is skin-coloured and opaque.
    "ct_skin": _preset("Skin", [
        (-1024, 0, 0, 0, 0), (-500, *SKIN, 0), (-250, *SKIN, 0.6), (1500, *SKIN, 0.9)]),
    # Soft tissue: fat faint and yellow, muscle red, bone a little, air clear.
    "ct_muscle": _preset("Soft tissue / muscle", [
        (-1024, 0, 0, 0, 0), (-200, *FAT, 0), (-100, *FAT, 0.004), (-40, *FAT, 0.002), (10, *MUSCLE, 0.05),
        (60, *MUSCLE, 0.12), (150, *MUSCLE, 0.02), (300, *BONE, 0.2), (1500, *BONE, 0.8)]),
    # Bone only.
    "ct_bone": _preset("Bone", [
        (-1024, 0, 0, 0, 0), (180, *BONE, 0), (350, *BONE, 0.5), (1500, *BONE, 1.0)]),
    # The demo's view of the leg: translucent skin, muscle, opaque bone.
    "ct_skin_muscle_bone": _preset("Skin, muscle and bone", [
        (-1024, 0, 0, 0, 0), (-400, *SKIN, 0), (-250, *SKIN, 0.02), (-150, *FAT, 0.002), (-30, *FAT, 0.001),
        (15, *MUSCLE, 0.04), (60, *MUSCLE, 0.1), (160, *MUSCLE, 0.02), (250, *BONE, 0.3), (600, *BONE, 0.9),
        (1500, *BONE, 1.0)]),
    # Fat only (about -150..-50 HU) and opaque enough to be what a click sees: the ramp for
    # marking fat (the demo session's fat marks).
    "ct_fat": _preset("Fat", [
        (-1024, 0, 0, 0, 0), (-200, *FAT, 0), (-150, *FAT, 0.3), (-50, *FAT, 0.3), (-20, *FAT, 0)]),
    # Air only, faint (a box of it surrounds the body): the ramp for marking air.
    "ct_air": _preset("Air", [
        (-1024, *AIR, 0.05), (-900, *AIR, 0.05), (-700, 0, 0, 0, 0), (1500, 0, 0, 0, 0)]),
    # The body surface as a ghost: only the air-to-skin transition (no tissue is this light),
    # about a voxel thick, so the skin shows as a faint envelope, strongest where seen edge-on.
    # The renders' context (Show: Context, the render templates).
    "ct_skin_ghost": _preset("Skin ghost", [
        (-1024, 0, 0, 0, 0), (-650, *SKIN, 0), (-450, *SKIN, 0.1), (-300, *SKIN, 0.1), (-200, 0, 0, 0, 0)]),
}

DEFAULT_PRESET = "ct_muscle"
