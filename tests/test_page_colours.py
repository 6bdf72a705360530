"""The pages' colours stay distinct for everyone: every pair of things a page draws (and each of them against
the table they are drawn on) differs by at least MIN_DELTA_E (CIEDE2000) under normal vision and under
simulated protanopia, deuteranopia and tritanopia. The simulation and the colour difference are written out
here in numpy (no colour library), each checked against its published figures."""

import itertools

import numpy as np
import pytest

from rope_planning.viz import meshcat_scene as ms
from rope_planning.viz.page_panels import LEGEND, PLAN_LEGEND

# Machado, Oliveira & Fernandes (2009), "A Physiologically-based Model for Simulation of Color Vision
# Deficiency", IEEE TVCG 15(6):1291-1298, matrices for severity 1.0 (dichromacy), applied to linear sRGB
# (www.inf.ufrgs.br/~oliveira/pubs_files/CVD_Simulation/CVD_Simulation.html).
MACHADO_2009 = {
    "protanopia": np.array([[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216],
                            [-0.003882, -0.048116, 1.051998]]),
    "deuteranopia": np.array([[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413],
                              [-0.011820, 0.042940, 0.968881]]),
    "tritanopia": np.array([[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602],
                            [0.004733, 0.691367, 0.303900]]),
}
VISIONS = ("normal", *MACHADO_2009)
SRGB_TO_XYZ = np.array([[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750],
                        [0.0193339, 0.1191920, 0.9503041]])  # IEC 61966-2-1, D65
D65 = np.array([0.95047, 1.0, 1.08883])
# ΔE00 >= 10 reads as "a different colour" at a glance even for small swatches (ΔE00 ~ 2 is a just noticeable
# difference); the old palette's worst pair (rope vs goal under protanopia) was 5.5.
MIN_DELTA_E = 10.0


def linear_rgb(color: int) -> np.ndarray:
    """0xRRGGBB -> [3] linear sRGB in [0, 1]."""
    c = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255]) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def lab(color: int, vision: str = "normal") -> np.ndarray:
    """CIELAB (D65) of `color` as seen with `vision` (Machado 2009 simulation, clipped to the gamut)."""
    rgb = linear_rgb(color)
    if vision != "normal":
        rgb = np.clip(MACHADO_2009[vision] @ rgb, 0.0, 1.0)
    t = (SRGB_TO_XYZ @ rgb) / D65
    f = np.where(t > (6 / 29) ** 3, np.cbrt(t), t / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def delta_e_2000(lab1: np.ndarray, lab2: np.ndarray) -> float:
    """CIEDE2000 colour difference (Sharma, Wu & Dalal 2005, "The CIEDE2000 color-difference formula:
    implementation notes, supplementary test data, and mathematical observations", Color Res. Appl. 30(1))."""
    (l1, a1, b1), (l2, a2, b2) = lab1, lab2
    c_mean = (np.hypot(a1, b1) + np.hypot(a2, b2)) / 2
    g = 0.5 * (1 - np.sqrt(c_mean ** 7 / (c_mean ** 7 + 25.0 ** 7)))
    a1p, a2p = (1 + g) * a1, (1 + g) * a2
    c1p, c2p = np.hypot(a1p, b1), np.hypot(a2p, b2)
    h1p, h2p = np.degrees(np.arctan2(b1, a1p)) % 360, np.degrees(np.arctan2(b2, a2p)) % 360
    dh = 0.0 if c1p * c2p == 0 else (h2p - h1p + 180) % 360 - 180
    d_hue = 2 * np.sqrt(c1p * c2p) * np.sin(np.radians(dh / 2))
    l_m, c_m = (l1 + l2) / 2, (c1p + c2p) / 2
    if c1p * c2p == 0:
        h_m = h1p + h2p
    elif abs(h1p - h2p) <= 180:
        h_m = (h1p + h2p) / 2
    else:
        h_m = (h1p + h2p + (360 if h1p + h2p < 360 else -360)) / 2
    t = (1 - 0.17 * np.cos(np.radians(h_m - 30)) + 0.24 * np.cos(np.radians(2 * h_m))
         + 0.32 * np.cos(np.radians(3 * h_m + 6)) - 0.20 * np.cos(np.radians(4 * h_m - 63)))
    r_c = 2 * np.sqrt(c_m ** 7 / (c_m ** 7 + 25.0 ** 7))
    s_l = 1 + 0.015 * (l_m - 50) ** 2 / np.sqrt(20 + (l_m - 50) ** 2)
    s_c, s_h = 1 + 0.045 * c_m, 1 + 0.015 * c_m * t
    r_t = -np.sin(np.radians(60 * np.exp(-(((h_m - 275) / 25) ** 2)))) * r_c
    dl, dc, dh_ = (l2 - l1) / s_l, (c2p - c1p) / s_c, d_hue / s_h
    return float(np.sqrt(dl ** 2 + dc ** 2 + dh_ ** 2 + r_t * dc * dh_))


def drawn_colours() -> dict[str, int]:
    """name -> colour of each distinct thing a page draws (legend entries sharing a colour draw the same
    thing: the executed path is the path of the rope's goal point), and the table they lie on."""
    colours: dict[str, int] = {}
    for key in PLAN_LEGEND:
        label, colour, _ = LEGEND[key]
        if colour not in colours.values():
            colours[key] = colour
    return {**colours, "table": ms.TABLE_COLOR}


@pytest.mark.parametrize("lab1, lab2, expected", [  # Sharma et al. 2005, table 1, pairs 1, 7, 17, 25
    ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
    ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
    ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
    ((60.2574, -34.0099, 36.2677), (60.4626, -34.1751, 39.4387), 1.2644),
])
def test_delta_e_2000_matches_published_pairs(lab1, lab2, expected):
    assert delta_e_2000(np.array(lab1), np.array(lab2)) == pytest.approx(expected, abs=1e-4)


def test_simulation_keeps_greys_and_merges_red_green_for_the_red_green_blind():
    grey = lab(0x808080)
    for vision in MACHADO_2009:  # each matrix's rows sum to 1: greys are seen as they are
        assert delta_e_2000(lab(0x808080, vision), grey) < 0.5
    red, green = 0xD62828, 0x2DBE4E  # far apart in normal vision, much closer for a deuteranope
    assert delta_e_2000(lab(red), lab(green)) > 60
    assert delta_e_2000(lab(red, "deuteranopia"), lab(green, "deuteranopia")) < 0.5 * delta_e_2000(lab(red), lab(green))


def test_every_pair_of_drawn_things_is_distinct_in_every_vision():
    colours = drawn_colours()
    assert {"rope", "goal_point", "gripper", "obstacle", "goal", "plan", "table"} <= set(colours)
    assert LEGEND["executed"][1] == LEGEND["goal_point"][1]
    too_close = []
    for (n1, c1), (n2, c2) in itertools.combinations(colours.items(), 2):
        for vision in VISIONS:
            d = delta_e_2000(lab(c1, vision), lab(c2, vision))
            if d < MIN_DELTA_E:
                too_close.append(f"{n1}/{n2} {vision}: {d:.1f}")
    assert not too_close, too_close


def test_the_old_palette_fails_the_check():
    """The check can fail: the palette before issue 22 (gripper red, goal point orange) does."""
    old = {"rope": 0xFFB000, "goal_point": 0xE8590C, "gripper": 0xD62828, "goal": 0x2DBE4E}
    worst = min(delta_e_2000(lab(c1, v), lab(c2, v))
                for (_, c1), (_, c2) in itertools.combinations(old.items(), 2) for v in VISIONS)
    assert worst < MIN_DELTA_E


def test_playback_hint_shows_on_animated_pages_only():
    from rope_planning.scenes import generate_scene
    from rope_planning.tasks import make_task
    from rope_planning.viz import scene_html
    from rope_planning.viz.page_panels import PANEL_CSS, PLAYBACK_HINT, legend_html

    assert PLAYBACK_HINT == "press Open Controls (top right) for play/pause"
    assert f'<div class="rp-hint" id="rp-hint">{PLAYBACK_HINT}</div>' in legend_html(("rope",))
    assert ".rp-hint { display: none;" in PANEL_CSS and "#replay .rp-hint { display: block; }" in PANEL_CSS
    task = make_task("dragging")
    scene = generate_scene(task, "free", 0)
    reveal = 'hint.style.display = "block"'
    animated = scene_html(task, scene, np.stack([scene.start, scene.start]))
    still = scene_html(task, scene)
    assert PLAYBACK_HINT in animated and reveal in animated
    assert PLAYBACK_HINT in still and reveal not in still  # in the legend, hidden by PANEL_CSS
