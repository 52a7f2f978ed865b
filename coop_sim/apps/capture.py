"""Frame capture of a recorded drive from the driver's seat to a video file (``coop-sim capture``).

The HMI's replay (:mod:`coop_sim.hmi.web`, in this process on a free loopback port) serves the run;
headless Chromium (Debian's, through Playwright) opens its driver view (``/driver``: the display
set-up's panels, the recorded gaze point, presses and selections) and the command steps the replay
timeline frame by frame: seek to the frame's time, wait until the browser has put that frame on
screen, take a screenshot. The frames are encoded by imageio-ffmpeg (its own ffmpeg binary; H.264
in an ``.mp4``), so the same run gives the same frames on every machine whatever its speed.

A run is a run directory (``coop-sim run --out``, ``coop-sim serve --out``'s ``run=N``), or one run
of a batch (``--run SCENARIO/MODE/SEED``) or of a study dataset (``--run participant=P/drive=N``).
The whole drive, a part of it (``--from``/``--to``), or a window around each press
(``--around-presses S``: S seconds before and after, one file per press, ``STEM-pressK.mp4``).
"""

from __future__ import annotations

import argparse
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coop_sim import atomic
from coop_sim.contracts.errors import RunDirError

READY_TIMEOUT_MS = 180_000
MISSING_ENCODER = "the video encoder is not installed: pip install 'coop-sim[video]' (imageio-ffmpeg, which ships its ffmpeg, and pillow)"


@dataclass(frozen=True, slots=True, kw_only=True)
class Clip:
    """One video to make: the run's times ``start_s`` to ``end_s`` into ``path``."""

    path: Path
    start_s: float
    end_s: float


@dataclass(frozen=True, slots=True, kw_only=True)
class CaptureOptions:
    fps: float = 30.0
    width_px: int = 1920
    height_px: int = 360
    display: Any = None
    """The driver's display set-up (:class:`coop_sim.human.display.Display`; None: the paper's)."""


def clips(replay: dict[str, Any], out: Path, *, start_s: float | None, end_s: float | None, around_s: float | None,
          press: int | None) -> list[Clip]:  # fmt: skip
    """The videos to make of a run (``replay``: :func:`coop_sim.hmi.replay.load_replay`'s answer)."""
    duration = float(replay["duration_s"])
    if around_s is None:
        a, b = max(0.0, start_s or 0.0), min(duration, duration if end_s is None else end_s)
        if b <= a:
            raise ValueError(f"--from {a:g} --to {b:g}: an empty part of a {duration:g} s drive; give --to after --from")
        return [Clip(path=out, start_s=a, end_s=b)]
    if around_s <= 0:
        raise ValueError(f"--around-presses {around_s:g}: give the seconds before and after each press (> 0)")
    presses = [float(p["t_s"]) for p in replay["presses"]]
    if not presses:
        raise ValueError(f"{replay['run_dir']}: the drive has no press to capture around; capture it whole (leave out --around-presses)")
    chosen = range(1, len(presses) + 1) if press is None else [press]
    if press is not None and not 1 <= press <= len(presses):
        raise ValueError(f"--press {press}: the drive has presses 1-{len(presses)}")
    return [
        Clip(path=out.with_name(f"{out.stem}-press{k}{out.suffix}"), start_s=max(0.0, presses[k - 1] - around_s),
             end_s=min(duration, presses[k - 1] + around_s))
        for k in chosen
    ]  # fmt: skip


def frame_times(clip: Clip, fps: float) -> list[float]:
    """The run times of a clip's frames: ``fps`` a second from its start, its end included when on the grid."""
    n = int((clip.end_s - clip.start_s) * fps + 1e-6) + 1
    return [clip.start_s + k / fps for k in range(n)]


def _encoder() -> Any:
    try:
        import imageio_ffmpeg
        import PIL  # noqa: F401  (the screenshots decoded)
    except ImportError:
        raise RuntimeError(MISSING_ENCODER) from None
    return imageio_ffmpeg


def _record(page: Any, clip: Clip, options: CaptureOptions, encoder: Any) -> int:
    """Step the page's replay through the clip's frames into its file (written whole or not at all)."""
    from PIL import Image

    clip.path.parent.mkdir(parents=True, exist_ok=True)
    size = (options.width_px, options.height_px)
    frames = 0
    with atomic.replacing(clip.path, suffix=clip.path.suffix) as tmp:
        writer = encoder.write_frames(str(tmp), size, fps=options.fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=2,
                                      quality=8, ffmpeg_log_level="error")  # fmt: skip
        writer.send(None)
        try:
            for t in frame_times(clip, options.fps):
                page.evaluate("t => window.driver.seek(t)", t)
                img = Image.open(io.BytesIO(page.screenshot(type="png"))).convert("RGB")
                writer.send(img.tobytes())
                frames += 1
        finally:
            writer.close()
    return frames


def _open(page: Any, url: str) -> None:
    """The driver view at ``url``, once it has its run (a loaded machine's SwiftShader is slow to start)."""
    problems: list[str] = []
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.goto(url)
    try:
        page.wait_for_function("window.driver && window.driver.state.ready", timeout=READY_TIMEOUT_MS)
    except Exception as exc:
        raise RuntimeError(
            f"the driver view at {url} did not start in {READY_TIMEOUT_MS / 1000:g} s ({'; '.join(problems) or exc})"
        ) from None


def capture(source: Path, out: Path, *, run: str | None = None, start_s: float | None = None, end_s: float | None = None,
            around_s: float | None = None, press: int | None = None, options: CaptureOptions | None = None) -> list[tuple[Path, int]]:  # fmt: skip
    """Capture a drive (``source``: a run directory, or a batch's or study's output with ``run``)
    from the driver's seat; returns each file written and its frame count."""
    from coop_sim.apps import headless
    from coop_sim.hmi.replay import load_batch_run, load_replay
    from coop_sim.hmi.web import replay_in_thread

    options = options or CaptureOptions()
    if options.width_px % 2 or options.height_px % 2 or options.width_px < 16 or options.height_px < 16:
        raise ValueError(f"--size {options.width_px}x{options.height_px}: give an even width and height of at least 16 px (H.264)")
    if options.fps <= 0:
        raise ValueError(f"--fps {options.fps:g}: give frames per second > 0")
    encoder = _encoder()
    dataset = (source / "summary").is_dir()
    if dataset and not run:
        raise RunDirError(
            f"{source}: a batch or study dataset; name one of its runs with --run SCENARIO/MODE/SEED or --run participant=P/drive=N"
        )
    replay = load_batch_run(source, run) if dataset and run else load_replay(source)
    todo = clips(replay, out, start_s=start_s, end_s=end_s, around_s=around_s, press=press)
    query = f"?capture=1&run={run}" if dataset and run else "?capture=1"
    written = []
    with replay_in_thread(source, options.display) as url, headless.chromium() as browser:
        ctx = browser.new_context(viewport={"width": options.width_px, "height": options.height_px}, device_scale_factor=1)
        page = ctx.new_page()
        _open(page, f"{url}driver{query}")
        error = page.evaluate("window.driver.state.error")
        if error:
            raise RunDirError(str(error))
        for clip in todo:
            written.append((clip.path, _record(page, clip, options, encoder)))
    return written


def study_capture(args: argparse.Namespace) -> Any:
    """The capture of ``coop-sim study report --videos``: a run's first press, ``--video-seconds`` around it."""
    options = CaptureOptions(fps=args.video_fps, width_px=args.video_size[0], height_px=args.video_size[1])

    def one(source: Path, run: str, out: Path) -> Path:
        [(path, frames)] = capture(source, out, run=run, around_s=args.video_seconds, press=1, options=options)
        print(f"{path}: {frames} frames at {options.fps:g}/s ({options.width_px}x{options.height_px})", flush=True)
        return path

    return one


def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r}: give WIDTHxHEIGHT in pixels, e.g. 1920x360")
    return int(w), int(h)


def add_parser(sub: Any, display_of: Any) -> None:
    """The ``capture`` subcommand (``display_of``: the CLI's ``--display`` resolver)."""
    c = sub.add_parser("capture", help="a recorded drive from the driver's seat (gaze, presses, selections) to a video file")
    c.add_argument("source", metavar="RUN_DIR|OUT", help="a run's directory, or a batch's or study's output (with --run)")
    c.add_argument("--run", default=None, help="one run of a batch (SCENARIO/MODE/SEED) or of a study dataset (participant=P/drive=N)")
    c.add_argument("--out", required=True, type=Path, help="the video file (.mp4); with --around-presses, STEM-pressK.mp4 per press")
    c.add_argument("--around-presses", type=float, default=None, metavar="S", help="a window of S seconds before and after each press")
    c.add_argument("--press", type=int, default=None, metavar="K", help="with --around-presses: only the K-th press (1-based)")
    c.add_argument("--from", dest="start_s", type=float, default=None, metavar="T", help="start at this run time (s)")
    c.add_argument("--to", dest="end_s", type=float, default=None, metavar="T", help="end at this run time (s)")
    c.add_argument("--fps", type=float, default=30.0, help="frames per second of run time (default 30)")
    c.add_argument("--size", type=_size, default=(1920, 360), metavar="WxH", help="the driver view's size in pixels (default 1920x360)")
    c.add_argument("--display", default=None, metavar="NAME|FILE.toml[:NAME]", help="the driver's display set-up (default paper3)")

    def cmd(args: argparse.Namespace) -> int:
        if args.press is not None and args.around_presses is None:
            raise ValueError("--press K needs --around-presses S (the window around that press)")
        options = CaptureOptions(fps=args.fps, width_px=args.size[0], height_px=args.size[1], display=display_of(args.display))
        done = capture(Path(args.source), args.out, run=args.run, start_s=args.start_s, end_s=args.end_s,
                       around_s=args.around_presses, press=args.press, options=options)  # fmt: skip
        for path, frames in done:
            print(f"{path}: {frames} frames at {args.fps:g}/s ({args.size[0]}x{args.size[1]})")
        return 0

    c.set_defaults(func=cmd)
