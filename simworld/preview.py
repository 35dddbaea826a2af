"""`simworld preview`: a town overview with the sampled camera poses, and a few pairs with
depth and labels side by side, as PNG. Nothing is written to a dataset; the images come from
the same planner and renderer as `simworld generate`.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from PIL import Image, ImageDraw

from simworld.classes import CLASSES
from simworld.geometry import OrthoCamera
from simworld.jobs import SampleRenderer, build_towns, make_jobs, render_scene
from simworld.render import Appearance, RenderOptions, make_renderer
from simworld.sampling import plan_scenario
from simworld.scenario import SPLITS, load_scenario

# Cityscapes-like colours per class id (void black).
CLASS_COLORS = np.array([[0, 0, 0], [128, 64, 128], [244, 35, 232], [70, 70, 70],
                         [107, 142, 35], [152, 251, 152], [0, 0, 142]], np.uint8)
SPLIT_COLORS = {"train": (255, 220, 0), "val": (0, 200, 255), "test_same": (255, 80, 200),
                "test_cross": (255, 120, 0)}


def colorize_labels(sem: np.ndarray) -> np.ndarray:
    """(H, W) class ids -> (H, W, 3) uint8; ids beyond the table are white."""
    table = np.vstack([CLASS_COLORS, np.full((256 - len(CLASS_COLORS), 3), 255, np.uint8)])
    return table[sem]


def colorize_depth(depth: np.ndarray, vmax: float | None = None,
                   valid: np.ndarray | None = None) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 with a perceptual colormap; invalid pixels (default:
    depth 0, nothing hit) are black. Heights may be negative: pass valid = class != 0."""
    valid = depth > 0 if valid is None else valid
    if vmax is None:
        vmax = float(np.percentile(depth[valid], 98)) if valid.any() else 1.0
    lo = float(depth[valid].min()) if valid.any() else 0.0
    t = np.clip((depth - lo) / max(vmax - lo, 1e-6), 0, 1)
    rgb = (matplotlib.colormaps["turbo"](t)[..., :3] * 255).astype(np.uint8)
    rgb[~valid] = 0
    return rgb


def _label(img: np.ndarray, text: str) -> np.ndarray:
    im = Image.fromarray(img)
    d = ImageDraw.Draw(im)
    d.rectangle([0, 0, 7 * len(text) + 6, 13], fill=(0, 0, 0))
    d.text((3, 1), text, fill=(255, 255, 255))
    return np.asarray(im)


def _row(images: list[tuple[np.ndarray, str]], height: int) -> np.ndarray:
    """Images scaled to one height (nearest: labels stay labels), captioned, side by side."""
    out = []
    for im, caption in images:
        h, w = im.shape[:2]
        scaled = np.asarray(Image.fromarray(im).resize((max(1, round(w * height / h)), height),
                                                       Image.NEAREST))
        out.append(_label(scaled, caption))
        out.append(np.full((height, 4, 3), 255, np.uint8))
    return np.concatenate(out[:-1], axis=1)


def town_overview(renderer, town, plans, size: int = 1024, max_poses: int = 400) -> np.ndarray:
    """Satellite view of the whole town with sample poses drawn (dot + heading, split colour)."""
    xmin, ymin, xmax, ymax = town.bounds
    ext = max(xmax - xmin, ymax - ymin)
    cam = OrthoCamera(size, ext / size, ((xmin + xmax) / 2, (ymin + ymax) / 2))
    rgb = renderer.render_ortho_rgb(cam, Appearance())
    im = Image.fromarray(rgb)
    d = ImageDraw.Draw(im)
    step = max(1, len(plans) // max_poses)   # a readable subset when there are thousands
    for p in plans[::step]:
        u, v = cam.project(np.array(p.pose[:2]))
        du, dv = np.cos(p.pose[3]) * 10, -np.sin(p.pose[3]) * 10
        c = SPLIT_COLORS[p.split]
        d.line([u, v, u + du, v + dv], fill=c, width=2)
        d.ellipse([u - 3, v - 3, u + 3, v + 3], fill=c)
    y = 4
    for s, c in SPLIT_COLORS.items():
        d.rectangle([4, y, 14, y + 10], fill=c)
        d.text((18, y), s, fill=(255, 255, 255))
        y += 14
    return np.asarray(im)


def pair_panel(sample) -> np.ndarray:
    """Ground RGB | depth | classes over satellite RGB | height | classes, with the position."""
    g = [(sample.ground_rgb, "ground"), (colorize_depth(sample.ground_depth), "depth"),
         (colorize_labels(sample.ground_semantic), "classes")]
    sat_rgb = sample.satellite_rgb.copy()
    m = sample.meta
    cam = OrthoCamera(m["satellite"]["size"], m["satellite"]["mpp"], tuple(m["satellite"]["center"]))
    pose = m["ground"]["pose"]
    u, v = cam.project(np.array([pose["x"], pose["y"]]))
    im = Image.fromarray(sat_rgb)
    d = ImageDraw.Draw(im)
    yaw = np.radians(pose["yaw_deg"])
    r = max(3, cam.size // 60)
    d.line([u, v, u + 4 * r * np.cos(yaw), v - 4 * r * np.sin(yaw)], fill=(255, 0, 0), width=2)
    d.ellipse([u - r, v - r, u + r, v + r], outline=(255, 0, 0), width=2)
    h, seen = sample.satellite_height, sample.satellite_semantic != 0
    s = [(np.asarray(im), "satellite"), (colorize_depth(h, float(h.max()), seen), "height"),
         (colorize_labels(sample.satellite_semantic), "classes")]
    top, bottom = _row(g, 256), _row(s, 512)
    w = max(top.shape[1], bottom.shape[1])
    pad = lambda a: np.pad(a, ((0, 0), (0, w - a.shape[1]), (0, 0)), constant_values=255)
    return np.concatenate([pad(top), np.full((4, w, 3), 255, np.uint8), pad(bottom)], axis=0)


def legend() -> str:
    return ", ".join(f"{i} {n}" for i, n in CLASSES.items())


def preview(scenario_path, out, samples: int = 4, seed: int | None = None) -> list[Path]:
    """Write overview_<town>.png for every town and pair_<sample>.png for a few samples."""
    scenario = load_scenario(scenario_path, seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    towns = build_towns(scenario, progress=False)
    plans = plan_scenario(scenario, towns)
    written = []
    sr = SampleRenderer(scenario, {t.town_id: render_scene(t) for t in towns})
    try:
        all_plans = [p for s in SPLITS for p in plans[s]]
        for i, town in enumerate(towns):
            with make_renderer(town.scene, scenario.render.backend,
                               RenderOptions(max_width=1024, max_height=1024)) as r:
                img = town_overview(r, town, [p for p in all_plans if p.town == i])
            path = out / f"overview_{town.town_id}.png"
            Image.fromarray(img).save(path)
            written.append(path)
        # a few samples, spread over the splits
        picked = {s: plans[s][:1] for s in SPLITS}
        rest = [p for s in SPLITS for p in plans[s][1:]]
        chosen = [p for s in SPLITS for p in picked[s]][:samples]
        chosen += rest[:max(0, samples - len(chosen))]
        for job in make_jobs(scenario, towns, chosen):
            sample = sr.render(job)
            path = out / f"pair_{job.plan.sample_id}.png"
            Image.fromarray(pair_panel(sample)).save(path)
            written.append(path)
    finally:
        sr.close()
    return written
