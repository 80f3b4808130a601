"""The offline replay page in a real browser: headless Chromium renders the
chaser from ``replay.html`` alone (file://, no server, no network).

The screenshot is judged by colour: a page whose WebGL scene did not render
shows only Meshcat's background, so the chaser's own colours (the bus, the
arm face plate, link1) must be there, with a tolerance for the lighting.
Hue is the robust measure: a lit surface is its diffuse colour scaled by the
light plus some white (ambient, specular), and neither changes the hue.
"""

import colorsys
import os
import signal
import subprocess
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import rgb_to_hsv
from matplotlib.image import imread

from saros_drake.cli import main
from saros_drake.model import models_dir

CHROMIUM = "/usr/bin/chromium"
DURATION = 5.0  # s of test6: the arm is moving by then
WINDOW = (1280, 800)  # px
# Virtual time the page gets before the screenshot (ms): the scene is decoded
# and drawn in the first few hundred; the rest lets the animation start.
VIRTUAL_TIME_BUDGET = 3000
# A hang guard: 59 s in CI beside other work, past 120 s twice on this VM
# the day it ran 5-15x slower than usual.
BROWSER_TIMEOUT = 300  # s
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",  # root in a container
    "--disable-gpu",
    # WebGL on the CPU: no GPU here, and Chromium's silent fallback to
    # SwiftShader is deprecated, so opt in to it explicitly.
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
)
# Hue tolerance (deg) around a diffuse colour's hue: covers the display
# gamma, which moves the hue of a saturated colour by a few degrees.
HUE_TOLERANCE = 8.0
# The arm face plate and the solar panels are both blue (hues 225° and 235°);
# only the plate is light (diffuse value 0.65 against 0.35), so its lit
# pixels are told apart by value, and its hue band is kept narrower.
PLATE_HUE_TOLERANCE = 6.0
PLATE_MIN_VALUE = 0.5
MIN_SATURATION = 0.3
MIN_VALUE = 0.15


def _diffuse(link: str, visual: str) -> tuple[float, float, float]:
    """The diffuse RGB of a visual of the chaser model."""
    root = ElementTree.parse(models_dir() / "chaser.sdf").getroot()
    node = root.find(f"./model/link[@name='{link}']/visual[@name='{visual}']/material/diffuse")
    assert node is not None, (link, visual)
    r, g, b, _ = (float(x) for x in node.text.split())
    return r, g, b


def _hue_deg(rgb) -> float:
    return 360.0 * colorsys.rgb_to_hsv(*rgb)[0]


def _hue_distance(hue: np.ndarray, reference: float) -> np.ndarray:
    difference = np.abs(hue - reference) % 360.0
    return np.minimum(difference, 360.0 - difference)


# Minimum share of the screenshot's pixels for each of the chaser's colours.
# The camera frames the satellite, its panels, the arm and the target: the
# bus covers about 2.4 % of the 1280 x 800 window, the plate 1 %, link1 0.08 %.
CHASER_COLOURS = {
    # name: (link, visual, minimum fraction of pixels, minimum value)
    "bus": ("satellite", "bus", 0.01, MIN_VALUE),
    "arm face plate": ("satellite", "arm_face", 0.002, PLATE_MIN_VALUE),
    "link1": ("link1", "upper_arm", 0.0001, MIN_VALUE),
}


def colour_counts(rgb: np.ndarray) -> dict[str, int]:
    """For each of :data:`CHASER_COLOURS`, the number of pixels of ``rgb``
    (H x W x 3, floats in [0, 1]) with that colour's hue (and enough
    saturation and value to have a hue at all)."""
    hsv = rgb_to_hsv(rgb)
    hue, saturation, value = 360.0 * hsv[..., 0], hsv[..., 1], hsv[..., 2]
    counts = {}
    for name, (link, visual, _, min_value) in CHASER_COLOURS.items():
        tolerance = PLATE_HUE_TOLERANCE if visual == "arm_face" else HUE_TOLERANCE
        near = (
            (_hue_distance(hue, _hue_deg(_diffuse(link, visual))) <= tolerance)
            & (saturation >= MIN_SATURATION)
            & (value >= min_value)
        )
        counts[name] = int(near.sum())
    return counts


def chaser_visible(rgb: np.ndarray) -> list[str]:
    """What is wrong with a screenshot that should show the chaser (empty:
    nothing)."""
    problems = []
    pixels = rgb.shape[0] * rgb.shape[1]
    levels = (rgb * 255).round().astype(np.uint32).reshape(-1, 3)
    distinct = len(np.unique(levels[:, 0] << 16 | levels[:, 1] << 8 | levels[:, 2]))
    if distinct < 1000:
        problems.append(f"only {distinct} distinct colours")
    counts = colour_counts(rgb)
    for name, (_, _, fraction, _) in CHASER_COLOURS.items():
        if counts[name] < fraction * pixels:
            problems.append(
                f"{name}: {counts[name]} pixels of its colour, fewer than "
                f"{fraction:.2%} of {pixels}"
            )
    return problems


def _chromium() -> str:
    """The Chromium binary. ``make test`` installs Debian's package when it
    is missing; the suite itself installs nothing."""
    if not Path(CHROMIUM).exists():
        pytest.fail(
            f"{CHROMIUM} is missing: `make test` installs Debian's chromium package "
            "(apt-get, as root), or install it yourself"
        )
    return CHROMIUM


def _screenshot(chromium: str, page: Path, png: Path, profile: Path) -> str:
    """Loads ``page`` in headless Chromium and writes a screenshot; returns
    the browser's output."""
    command = [
        chromium,
        *CHROMIUM_FLAGS,
        f"--user-data-dir={profile}",
        f"--screenshot={png}",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
        f"--virtual-time-budget={VIRTUAL_TIME_BUDGET}",
        page.resolve().as_uri(),
    ]
    # Its own process group: on a timeout the browser's helpers go with it.
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        output, _ = process.communicate(timeout=BROWSER_TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        output, _ = process.communicate()
        pytest.fail(f"Chromium did not finish within {BROWSER_TIMEOUT} s:\n{output[-3000:]}")
    assert process.returncode == 0, output[-3000:]
    return output


def test_the_colour_check_rejects_a_blank_page_and_a_background():
    blank = np.ones((WINDOW[1], WINDOW[0], 3))
    assert chaser_visible(blank)
    # Meshcat's background: a vertical grey-blue gradient, many colours but
    # none of the chaser's.
    shade = np.linspace(0.75, 0.95, WINDOW[1])[:, None, None]
    gradient = np.broadcast_to(shade * np.array([0.95, 0.95, 1.0]), blank.shape)
    problems = chaser_visible(gradient)
    assert any("bus" in problem for problem in problems), problems
    # The solar panels' dark blue is not the arm face plate's.
    panel = np.broadcast_to(np.array(_diffuse("satellite", "solar_panel_plus_y")), blank.shape)
    assert colour_counts(panel)["arm face plate"] == 0


def test_the_colour_check_accepts_the_chaser_colours():
    # A grey background with many distinct colours, ...
    image = np.ones((WINDOW[1], WINDOW[0], 3)) * 0.8
    image[:, :, 0] = np.linspace(0.7, 0.9, WINDOW[0])[None, :]
    image[:, :, 1] = np.linspace(0.7, 0.9, WINDOW[1])[:, None]
    rows = iter(range(0, WINDOW[1], 100))
    for link, visual, _, _ in CHASER_COLOURS.values():
        # ... and a patch of each colour, dimmed by the lighting, a little white added.
        row = next(rows)
        image[row : row + 100, :300] = 0.8 * np.array(_diffuse(link, visual)) + 0.05
    assert chaser_visible(image) == []


def test_replay_page_renders_the_chaser_in_headless_chromium(tmp_path):
    chromium = _chromium()
    # The replay exactly as `saros run` writes it.
    out = tmp_path / "run"
    assert main(["run", "test6", "--duration", str(DURATION), "--out", str(out)]) in (0, 1)
    page = out / "replay.html"
    png = tmp_path / "replay.png"
    output = _screenshot(chromium, page, png, tmp_path / "chromium-profile")
    assert png.is_file(), output[-3000:]
    rgb = imread(png)[..., :3].astype(float)
    assert rgb.shape[:2] == (WINDOW[1], WINDOW[0])
    counts = colour_counts(rgb)
    print(f"\nscreenshot {png}: chaser colour pixels {counts}")
    assert chaser_visible(rgb) == [], (png, counts)
