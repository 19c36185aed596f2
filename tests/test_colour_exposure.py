"""A look's exposure found from the blocks' own colours: under a quarter less or more light
every colour is still named right, and a lone top keeps the calibration's exposure."""

import numpy as np
import pytest

from rexarm_sim.camera.sim import SimKinect
from rexarm_sim.perception import BlockDetector, load_calibration
from rexarm_sim.perception.colour import ColourClassifier, estimate_exposure
from rexarm_sim.plant import BlockParams, LightingParams, Plant
from rexarm_sim.randomize import DEFAULT_RANDOMIZE_TOML, load_randomization
from rexarm_sim.twin import Block, Twin
from rexarm_sim.workcell import BLOCK_COLOURS, BLOCK_SIZE_M, COLOUR_NAMES, TWIN_CALIBRATION


@pytest.mark.parametrize("k", [0.72, 0.8, 1.0, 1.2])
def test_the_exposure_of_the_whole_palette_is_found(k):
    seen = np.clip(np.array(list(BLOCK_COLOURS.values()), float) * k, 0, 255)
    assert estimate_exposure(BLOCK_COLOURS, seen) == pytest.approx(k, abs=0.03)


def test_a_lone_top_under_the_calibrations_light_keeps_its_exposure():
    one = np.array([BLOCK_COLOURS["red"]], float)
    assert estimate_exposure(BLOCK_COLOURS, one) == pytest.approx(1.0, abs=0.03)
    assert estimate_exposure(BLOCK_COLOURS, np.zeros((0, 3))) == 1.0


def test_a_scaled_classifier_names_dimmed_colours_that_the_nominal_one_gets_wrong():
    nominal = ColourClassifier(BLOCK_COLOURS)
    dim_pink = np.array(BLOCK_COLOURS["pink"], float) * 0.72
    assert nominal.classify(dim_pink)[0] != "pink"  # what the lab's dimmer light did before
    assert nominal.at_exposure(0.72).classify(dim_pink)[0] == "pink"


@pytest.mark.parametrize("scale", [0.75, 1.25])
def test_every_colour_is_named_under_a_quarter_less_or_more_light(scale):
    cal = load_calibration(TWIN_CALIBRATION)
    blocks = [Block(f"b{i}", (0.17 * np.cos(np.radians(45 * i + 10)), 0.17 * np.sin(np.radians(45 * i + 10)), 0.0),
                    yaw_rad=0.3, colour=c) for i, c in enumerate(COLOUR_NAMES)]
    twin = Twin(blocks=blocks, plant=Plant(lighting=LightingParams(scale=scale)))
    twin.step(50)
    dets = BlockDetector(cal).detect([SimKinect(twin, seed=3).grab() for _ in range(2)])
    for b in blocks:
        d = min(dets, key=lambda d: float(np.hypot(*(d.xyz_m[:2] - b.xyz_m[:2]))))
        assert np.hypot(*(d.xyz_m[:2] - b.xyz_m[:2])) < 0.01 and d.colour == b.colour, (b.colour, d.colour)


@pytest.mark.parametrize("pair", [("blue", "violet"), ("red", "pink")])
def test_neighbours_of_near_colours_keep_their_own_centres_in_dim_light(pair):
    # Blue and violet (red and pink) are nearer each other than twice a pixel's colour reach:
    # side by side, 6 mm apart (neighbours in a line of a randomised line 'em up run), each
    # outline must keep to its own face.
    cal = load_calibration(TWIN_CALIBRATION)
    spots, yaw = [(-0.0124, -0.1328), (-0.0483, -0.1516)], np.radians(27.6)
    blocks = [Block(f"b{i}", (*xy, 0.0), yaw_rad=yaw, colour=colour) for i, (xy, colour) in enumerate(zip(spots, pair))]
    twin = Twin(blocks=blocks, plant=Plant(lighting=LightingParams(scale=0.84)))
    twin.step(50)
    dets = BlockDetector(cal).detect([SimKinect(twin, seed=1).grab() for _ in range(3)])
    for b in blocks:
        d = next(d for d in dets if d.colour == b.colour)
        assert np.hypot(*(d.xyz_m[:2] - b.xyz_m[:2])) < 0.002, (b.colour, d.xyz_m, b.xyz_m)


@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_the_top_of_an_eight_high_stack_is_sampled_clear_of_the_parallax(scale):
    # The registration is one affine map, fitted near the board: a top 0.3 m up has its depth
    # face ~7 px along the rows from its RGB face, and a sample from the depth face took in the
    # board beside it (a pink top then sat half-way to violet). The sample keeps clear of that.
    cal = load_calibration(TWIN_CALIBRATION)
    base, yaw = np.array([-0.023, -0.129]), 1.395
    blocks = [Block(f"b{k}", (*(base + ([-0.006, -0.003] if k == 7 else [0.0, 0.0])), k * BLOCK_SIZE_M), yaw_rad=yaw, colour=c)
              for k, c in enumerate(COLOUR_NAMES)]
    twin = Twin(blocks=blocks, plant=Plant(lighting=LightingParams(scale=scale)))
    twin.step(50)
    det = BlockDetector(cal)
    top = max(det.detect([SimKinect(twin, seed=0).grab()]), key=lambda d: d.xyz_m[2])
    # (the light level still comes from the plain samples, so the confidence stays under a
    # low top's; a sample that takes in the board reads pink at a third of this or as violet)
    assert (top.colour, top.level) == ("pink", 7) and top.confidence > 0.4, top
    assert det.parallax_px(8 * BLOCK_SIZE_M) > 5.0 > det.parallax_px(BLOCK_SIZE_M) >= 0.0


def _stack(offsets_mm: list[tuple[float, float]], plant: Plant) -> tuple[Twin, list]:
    """A stack in the palette's order, block k at offsets_mm[k] (x, y) [mm]; three frames of it."""
    blocks = [Block(f"b{k}", (x / 1e3, y / 1e3, k * BLOCK_SIZE_M), yaw_rad=0.0, colour=c)
              for k, ((x, y), c) in enumerate(zip(offsets_mm, COLOUR_NAMES))]
    twin = Twin(blocks=blocks, plant=plant)
    twin.step(50)
    return twin, [SimKinect(twin, seed=s).grab() for s in range(3)]


def test_a_lone_leaning_eight_high_stack_keeps_its_top_pink_and_in_place_in_dim_light():
    # All eight blocks in one stack that steps to and fro (a randomised stack 'em high run's):
    # the camera sees only the top and a strip of a face below. The top's plain sample (from its
    # depth face, off its RGB face by the parallax) took in the board and set the light level a
    # quarter up, and pink read as red; its face was cut to a disc of a block at the board's
    # scale (it is twice that 0.3 m up), and its centre came out 7 mm off.
    cal = load_calibration(TWIN_CALIBRATION)
    steps = [(-127.6, 22.4), (-126.5, 25.1), (-124.7, 27.9), (-117.3, 28.0), (-116.4, 28.1), (-117.5, 26.6),
             (-123.6, 27.2), (-131.1, 29.0)]
    twin, frames = _stack(steps, Plant(lighting=LightingParams(scale=0.89), blocks=BlockParams(tint_rgb=(-6.5, -5.0, -2.3))))
    top = max(BlockDetector(cal).detect(frames), key=lambda d: d.xyz_m[2])
    truth = twin.body_pose("b7")[:3, 3]
    assert (top.colour, top.level) == ("pink", 7), top
    assert np.hypot(*(top.xyz_m[:2] - truth[:2])) < 0.002, (top.xyz_m, truth)


@pytest.mark.parametrize("n", [4, 6, 8])
def test_the_top_of_a_straight_stack_is_found_where_it_stands(n):
    # The face is sought at its own image scale and its RGB outline as far off its depth face
    # as the parallax puts it: before, the centre came out 1.5 (4 high) to 7.4 mm (8 high) off.
    cal = load_calibration(TWIN_CALIBRATION)
    twin, frames = _stack([(-120.0, 30.0)] * n, Plant())
    top = max(BlockDetector(cal).detect(frames), key=lambda d: d.xyz_m[2])
    truth = twin.body_pose(f"b{n - 1}")[:3, 3]
    assert (top.colour, top.level) == (COLOUR_NAMES[n - 1], n - 1), top
    assert np.hypot(*(top.xyz_m[:2] - truth[:2])) < 0.0015, (top.xyz_m, truth)


def _lab_ranges():
    """The default randomisation's lighting scale and block tint ranges."""
    ranges = load_randomization(DEFAULT_RANDOMIZE_TOML).ranges
    return ranges["lighting.scale"], ranges["blocks.tint_rgb"]


@pytest.mark.parametrize("colour", ["pink", "red"])
def test_a_lone_pink_or_red_top_keeps_its_name_over_the_labs_lights_and_tints(colour):
    # A lone top says little about the light: a dim pink is also a red at the calibration's
    # exposure (11 Lab off), and the exposure was kept at 1 unless another explained the top
    # clearly better, so a pink under a quarter less light read as red (6 % of the draws).
    # Seen as the twin renders it: (reference + tint) * light, clipped.
    light, tint = _lab_ranges()
    rng = np.random.default_rng(14)
    clf = ColourClassifier(BLOCK_COLOURS)
    named = []  # (name, the tint's largest component)
    for _ in range(400):
        t = rng.uniform(tint.low, tint.high, 3)
        seen = np.clip(np.clip(np.array(BLOCK_COLOURS[colour]) + t, 0, 255) * rng.uniform(light.low, light.high), 0, 255)
        named.append((clf.at_exposure(estimate_exposure(BLOCK_COLOURS, seen[None])).classify(seen)[0], np.abs(t).max()))
    # all with a tint within 70 % of the range; at its corners (green and blue tinted apart,
    # towards the other's hue) a lone top is all but ambiguous
    assert all(n == colour for n, t in named if t <= 0.7 * tint.high), named
    assert sum(n != colour for n, _ in named) <= 0.02 * len(named)


def test_the_arms_grey_faces_between_black_and_green_do_not_move_the_exposure():
    # A slide's look in a randomised block mover 3-stack run: one blue top and the arm's grey
    # faces, each 20-24 Lab from black and green, nearer one or the other as the exposure
    # moves. Renaming them is no reason to leave the calibration's exposure; a top renamed
    # must match its new colour as a block's top does.
    seen = [(36, 36, 39), (54, 54, 57), (77, 78, 81), (75, 79, 124), (44, 44, 47), (127, 127, 133), (131, 131, 136)]
    assert estimate_exposure(BLOCK_COLOURS, np.array(seen, float)) == 1.0

@pytest.mark.parametrize("n", [7, 8])
def test_a_dim_warm_pink_beside_a_tall_stack_and_alone_on_it_reads_pink(n):
    # A randomised stack 'em high run's last looks (light 0.77, tint +8/+4/-4): the pink block
    # beside a seven-high stack, then alone on top of the eight. The stack top's plain sample
    # (on its depth face, off its RGB face by the parallax) took in the board and set the light
    # a sixth too bright, and pink read as red; alone, the calibration's exposure was kept (the
    # plain sample, which takes in the board or the face below as the stack stands, decided).
    cal = load_calibration(TWIN_CALIBRATION)
    plant = Plant(lighting=LightingParams(scale=0.77), blocks=BlockParams(tint_rgb=(8.12, 3.69, -3.97)))
    x, y = (-0.12, 0.03) if n == 7 else (0.1, 0.1)
    blocks = [Block(f"b{k}", (x, y, k * BLOCK_SIZE_M), yaw_rad=0.2, colour=c) for k, c in enumerate(COLOUR_NAMES[:n])]
    if n == 7:
        blocks.append(Block("pink", (0.0, -0.17, 0.0), yaw_rad=0.4, colour="pink"))
    twin = Twin(blocks=blocks, plant=plant)
    twin.step(50)
    dets = BlockDetector(cal).detect([SimKinect(twin, seed=s).grab() for s in range(2)])
    assert sorted((d.colour, d.level) for d in dets) == ([("pink", 0), ("violet", 6)] if n == 7 else [("pink", 7)]), dets
