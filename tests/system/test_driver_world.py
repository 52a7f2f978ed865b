"""The driver's world view in Chromium: vehicle types told apart by their silhouettes at 150 m, the
cockpit's instruments (speed, indicator, the button's feedback), and the GUI's layers only when
the drive asks for them in the driver view.

Pixels of the page's screenshots; the scenes are the driver tests' (``test_driver.scene``).
"""

from __future__ import annotations

import itertools

import pytest

from coop_sim.apps import headless
from coop_sim.human.display import load_display
from tests.helpers import start_hmi, with_token
from tests.system.test_driver import TYPES, differs, open_driver, scene, screenshot

PANEL = {"width": 1920, "height": 1080}  # one of paper3's panels at its own resolution


@pytest.fixture(scope="module")
def hmi(tmp_path_factory):
    proc, url = start_hmi("--zenoh-port", str(headless.free_port()), "--display", "paper3", log=tmp_path_factory.mktemp("hmi") / "hmi.log")
    yield url
    proc.stop()


def mask(img, empty, box) -> set[tuple[int, int]]:
    """The pixels within ``box`` (x0, y0, x1, y1) that differ from the empty road."""
    x0, y0, x1, y1 = box
    return {(x, y) for y in range(y0, y1) for x in range(x0, x1) if differs(img.getpixel((x, y)), empty.getpixel((x, y)), 14)}


def iou(a: set, b: set) -> float:
    return len(a & b) / max(1, len(a | b))


def test_each_vehicle_type_is_told_apart_by_its_silhouette_at_150_m(browser, hmi, tmp_path) -> None:
    """Each type alone 150 m ahead in the next lane on the centre panel at 1920 x 1080: its
    silhouette (the pixels it changed) overlaps every other type's by less than it overlaps its own
    with another paint; so it is the shape that tells them apart, not the colour."""
    model = load_display("paper3")
    ctx, page, errors = open_driver(browser, with_token(hmi + "driver?panel=1"), PANEL)
    s, d = 250.0, 7.0
    hit = model.project((s - 2.0, d, 1.5), 100.0, 3.5, 0.0)
    assert hit is not None and hit[0] == "centre"
    cx, cy = round(hit[1]), round(hit[2])
    box = (cx - 60, cy - 70, cx + 60, cy + 40)
    empty = screenshot(page, scene([]))
    shapes: dict[str, list[set]] = {}
    for vtype, (length, width, _) in TYPES.items():
        for seed in ("a", "b7"):  # two ids: two paints
            v = {"id": f"{vtype}-{seed}", "vtype": vtype, "s_m": s + length / 2 - 2.25, "d_m": d, "length_m": length, "width_m": width}
            img = screenshot(page, scene([v]))
            shapes.setdefault(vtype, []).append(mask(img, empty, box))
    img.crop(box).save(tmp_path / "bus.png")
    paints = page.evaluate("window.driver.vehicleInfo('bus-b7')")
    assert paints["model"] == "bus"
    for vtype, (a, b) in shapes.items():
        assert len(a) > 150, f"{vtype}: {len(a)} pixels at 150 m"
        assert iou(a, b) > 0.95, f"{vtype}: another paint changed its silhouette (overlap {iou(a, b):.2f})"
    for (t1, (a1, b1)), (t2, (a2, _)) in itertools.combinations(shapes.items(), 2):
        assert iou(a1, a2) < min(0.85, iou(a1, b1) - 0.1), f"{t1} and {t2} overlap {iou(a1, a2):.2f}: not told apart by shape"
    ctx.close()
    assert not errors, errors


def green(p: tuple[int, ...]) -> bool:
    return p[1] > 150 and p[1] > p[0] + 60 and p[1] > p[2] + 40


def test_the_cockpit_shows_speed_indicator_and_the_buttons_feedback(browser, hmi) -> None:
    """The head-up instruments: the speed in km/h, the indicator arrow lit in its flash's on phase
    and dark in its off phase, and after a press the feedback light green with the selected
    vehicle's outline and name."""
    ctx, page, errors = open_driver(browser, with_token(hmi + "driver"), {"width": 1536, "height": 288})
    sports = {"id": "sports_car", "vtype": "sports_car", "s_m": 160.0, "d_m": 0.0}

    def at(t_s: float, **ego) -> dict:
        msg = scene([sports])
        msg["t_s"] = t_s
        msg["ego"].update(ego)
        return msg

    img = screenshot(page, at(2.0, speed_mps=25.0, indicator_left=True))  # 1.5 Hz: 2.0-2.1 s is an on phase
    shown = page.evaluate("window.driver.state.cockpit")
    assert shown["speed_kmh"] == 90 and shown["indicator_left"] is True and shown["indicator_right"] is False
    left, right = page.evaluate("['indicator_left', 'indicator_right'].map((n) => window.driver.cockpitPixel(n))")
    assert left["panel"] == right["panel"] == "centre"
    assert green(img.getpixel((round(left["x"]), round(left["y"])))), img.getpixel((round(left["x"]), round(left["y"])))
    assert not green(img.getpixel((round(right["x"]), round(right["y"]))))
    speed = page.evaluate("window.driver.cockpitPixel('speed')")
    near = [img.getpixel((round(speed["x"]) + dx, round(speed["y"]) + dy)) for dx in range(-12, 13) for dy in range(-6, 7)]
    assert sum(min(p) > 200 for p in near) > 10, "no white digits where the speed is shown"
    img = screenshot(page, at(2.4, speed_mps=25.0, indicator_left=True))  # 2.4-2.5 s: the off phase
    assert page.evaluate("window.driver.state.cockpit.indicator_left") is False
    assert not green(img.getpixel((round(left["x"]), round(left["y"]))))
    light = page.evaluate("window.driver.cockpitPixel('light')")
    assert not green(img.getpixel((round(light["x"]), round(light["y"])))), "the light is off before any press"
    # a press's feedback, as the WebSocket hands it to the page
    page.evaluate(
        "window.driver.state.feedback.push({schema: 'coop.feedback/1', t_s: 2.5, reason: 'selected', selected: 'sports_car', direction: 'left'})"
    )
    img = screenshot(page, at(2.6, speed_mps=26.0))
    shown = page.evaluate("window.driver.state.cockpit")
    assert shown["light"] == "selected" and shown["outline"]["vtype"] == "sports_car" and shown["speed_kmh"] == 94
    assert green(img.getpixel((round(light["x"]), round(light["y"]))))
    outline = page.evaluate("window.driver.cockpitPixel('outline')")
    box = [img.getpixel((round(outline["x"]) + dx, round(outline["y"]) + dy)) for dx in range(-40, 41) for dy in range(-20, 12)]
    assert sum(green(p) for p in box) > 15, "no outline of the selected vehicle"
    img = screenshot(page, at(5.5, speed_mps=26.0))  # the feedback is shown for 2.5 s
    assert page.evaluate("window.driver.state.cockpit.light") == "idle"
    assert not green(img.getpixel((round(light["x"]), round(light["y"]))))
    ctx.close()
    assert not errors, errors


def arrow_red(p: tuple[int, ...]) -> bool:
    """A pixel of the GUI's red (its prediction arrows, 0xff1010; the selection, 0xe01010, lit)."""
    return p[0] > 110 and p[1] < 50 and p[2] < 50


def plan_colour(p: tuple[int, ...]) -> bool:
    """A pixel of the plan's arrow (0x00e0a0, three quarters over the asphalt)."""
    return p[0] < 80 and p[1] > 140 and p[2] > 100


def box_of(page, points: list[list[float]], pad: int = 2) -> tuple[int, int, int, int] | None:
    """The page's box around road points [s, d, h] (None: one is not drawn on a panel)."""
    px = [page.evaluate("p => window.driver.scenePixel(p)", p) for p in points]
    if any(q is None for q in px):
        return None
    xs, ys = [q["x"] for q in px], [q["y"] for q in px]
    return round(min(xs)) - pad, round(min(ys)) - pad, round(max(xs)) + pad + 1, round(max(ys)) + pad + 1


def count(img, box, test) -> int:
    x0, y0, x1, y1 = box
    return sum(test(img.getpixel((x, y))) for y in range(max(0, y0), min(img.height, y1)) for x in range(max(0, x0), min(img.width, x1)))


def test_the_gui_layers_are_in_the_driver_view_only_when_the_drive_asks(browser, hmi, tmp_path) -> None:
    """A predicted cut-in (its red arrow), a selected van (its red), the plan's arrow and the ego
    lane's tint: with the driver-view layers off (the scene without ``driver_layers``, the default,
    or ``"off"``) the driver view's pixels are those of the same scene without any layer, and no
    arrow-red or plan-coloured pixel is where the arrow, the van and the plan are; with them on
    (``driver_layers: "on"``) all four appear there, so the check can see a layer. Today's view
    (``?world=plain``) follows the same setting."""
    ctx, page, errors = open_driver(browser, with_token(hmi + "driver"), {"width": 1536, "height": 288})
    cars = [{"id": "a", "vtype": "car", "s_m": 130.0, "d_m": 0.0}, {"id": "b", "vtype": "van", "s_m": 125.0, "d_m": 7.0},
            {"id": "c", "vtype": "sports_car", "s_m": 160.0, "d_m": 3.5}]  # fmt: skip
    bare = scene(cars)
    layered = scene(
        [{**cars[0], "predicted": "left", "p_change_left": 0.9}, {**cars[1], "selected": True}, {**cars[2], "predicted": "right"}]
    )
    layered["plan"] = {"behaviour": "left", "sd_m": [[100.0 + 10 * k, 3.5 + 0.2 * k] for k in range(12)]}
    page.evaluate("m => window.driver.show(m)", bare)
    # the cut-in's arrow: beside car a on its left (d 1.15-3.55 m, 0.25-1.75 m up); the van's rear; the plan 15-25 m ahead
    places = {
        "arrow": [[130.0, d, h] for d in (1.3, 3.4) for h in (0.4, 1.6)],
        "van": [[125.0 - 2.75, d, h] for d in (6.4, 7.6) for h in (0.7, 1.6)],
        "plan": [[s, 3.5 + 0.02 * (s - 100.0) + e, 0.04] for s in (115.0, 125.0) for e in (-0.3, 0.3)],
    }
    boxes = {k: box_of(page, v) for k, v in places.items()}
    assert all(boxes.values()), boxes
    tint = page.evaluate("p => window.driver.scenePixel(p)", [112.0, 2.4, 0.0])
    tint = (round(tint["x"]), round(tint["y"]))
    for world in ("world", "plain"):
        page.evaluate("w => window.driver.world(w)", world)
        plain = screenshot(page, bare)
        for setting in (None, "off", "on"):
            msg = layered if setting is None else {**layered, "driver_layers": setting}
            img = screenshot(page, msg)
            img.save(tmp_path / f"{world}-{setting}.png")
            assert page.evaluate("window.driver.state.layers") == ("on" if setting == "on" else "off")
            changed = sum(
                differs(plain.getpixel((x, y)), img.getpixel((x, y)), 30) for x in range(0, img.width) for y in range(0, img.height)
            )
            red = count(img, boxes["arrow"], arrow_red)
            van = count(img, boxes["van"], arrow_red)
            green = count(img, boxes["plan"], plan_colour)
            tinted = differs(plain.getpixel(tint), img.getpixel(tint), 8)
            got = f"{world}, driver_layers {setting}: {changed} pixels changed, arrow {red}, van {van}, plan {green}, tint {tinted}"
            if setting != "on":
                assert changed == 0 and red == 0 and van == 0 and green == 0 and not tinted, got
            else:
                assert changed > 300 and red > 20 and van > 10 and tinted, got
                assert green > 10 or world == "plain", got  # the plain view never drew a plan
    # a drive without the layers has none to show anywhere: driver_layers on changes nothing
    page.evaluate("w => window.driver.world(w)", "world")
    off = {**layered, "layers": "off", "driver_layers": "on", "plan": None}
    off["vehicles"] = [{**v, "predicted": None, "selected": False} for v in off["vehicles"]]
    screenshot(page, off)
    assert page.evaluate("window.driver.state.layers") == "off"
    ctx.close()
    assert not errors, errors


def test_each_panel_draws_only_what_it_sees_and_the_pixels_stay_the_same(browser, hmi) -> None:
    """Per-panel culling (``driver_cull.js``): every type ahead, beside and behind the ego, some at
    the panels' edges, the ego turned a little; the three panels' pixels are those of drawing every
    instance in every panel (``?cull=0``), with far fewer triangles drawn."""
    places = [("car", 135.0, 0.0), ("sports_car", 111.0, 6.2), ("van", 160.0, 3.8), ("truck", 190.0, 7.0), ("bus", 150.0, 0.0),
              ("car", 104.0, -1.5), ("car", 101.0, 7.0), ("van", 99.0, 0.2), ("truck", 80.0, 0.0), ("car", 60.0, 7.0),
              ("sports_car", 300.0, 3.5), ("bus", 118.0, 7.4)]  # fmt: skip
    cars = [{"id": f"{t}{i}", "vtype": t, "s_m": s, "d_m": d, "length_m": TYPES[t][0], "width_m": TYPES[t][1], "brake_light": i % 2 == 0}
            for i, (t, s, d) in enumerate(places)]  # fmt: skip
    msg = scene(cars, ego_yaw_rad=0.04)
    shots, work = {}, {}
    for query in ("", "?cull=0"):
        ctx, page, errors = open_driver(browser, with_token(hmi + "driver" + query), {"width": 1536, "height": 288})
        shots[query] = screenshot(page, msg)
        work[query] = page.evaluate("window.driver.frameWork()")
        ctx.close()
        assert not errors, errors
    a, b = shots[""], shots["?cull=0"]
    changed = sum(differs(a.getpixel((x, y)), b.getpixel((x, y)), 0) for x in range(a.width) for y in range(a.height))
    assert changed == 0, f"{changed} pixels differ with the culling"
    assert work[""]["triangles"] < 0.6 * work["?cull=0"]["triangles"], work


def test_a_frames_fragments_count_its_pixel_work(browser, hmi) -> None:
    """``frameFragments()`` (the benchmark's pixel work): one per fragment that passes the depth
    test, so a bus ahead adds its own, and no pixel counts a fragment it does not draw."""
    ctx, page, errors = open_driver(browser, with_token(hmi + "driver?panel=1"), {"width": 640, "height": 360})
    counts = {}
    for name, cars in (("empty", []), ("bus", [{"id": "b", "vtype": "bus", "s_m": 130.0, "d_m": 3.5, "length_m": 12.0, "width_m": 2.55}])):
        screenshot(page, scene(cars))
        counts[name] = page.evaluate("window.driver.frameFragments()")
    ctx.close()
    assert not errors, errors
    empty, bus = counts["empty"], counts["bus"]
    assert empty["pixels"] == 640 * 360, empty
    # the road, the grass and the cockpit fill the lower part, the sky above has no fragment
    assert 0.3 * empty["pixels"] < empty["covered"] < empty["pixels"], empty
    # a covered pixel is drawn once or a few times (one counter step per fragment, not the output's sRGB step of 13)
    assert empty["covered"] <= empty["fragments"] < 2 * empty["covered"], empty
    assert bus["fragments"] > empty["fragments"] and bus["covered"] >= empty["covered"], (empty, bus)
