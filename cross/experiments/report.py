"""`cross report RUN|DIR --out FILE.html`: a self-contained HTML page (PNGs embedded base64).

Run folder: metrics tables of every metrics-SPLIT.json, error CDFs per setting (from the
predictions files), and for a few samples of the split: the ground image with its nodes
(colour = scale), the satellite tile with the true (blue), initial (grey) and predicted
(orange) poses and the nodes projected with the predicted pose (green: within `match_m` of
their projection with the true pose, red: farther), the score map over (x, y) at the best
yaw, and predicted vs true depth (maps and per-node scatter).
Experiment folder: results.md's tables, the CDF plots, and the sample panel of its first run.
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import torch

from simworld.config import ConfigError
from simworld.geometry import ortho_project

from cross.data.datasets import make_dataset
from cross.data.derive import NoiseSetting
from cross.data.loader import collate
from cross.evaluation.config import search_config
from cross.evaluation.metrics import read_predictions
from cross.evaluation.predict import EVAL_KEYS
from cross.models.alignment import to_world
from cross.models.inference import localize
from cross.train.run_folder import load_run, run_data

SCALE_COLOURS = ("#e41a1c", "#ff7f00", "#4daf4a", "#377eb8")


def _plt():
    matplotlib.use("Agg")
    return plt


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    _plt().close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def _img(b64: str, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{b64}">'


def _fmt(v) -> str:
    if isinstance(v, dict):
        return " / ".join(_fmt(x) for x in v.values())
    if isinstance(v, float):
        if abs(v) < 5e-4:
            return "0"
        return f"{v:.3g}" if abs(v) < 100 else f"{v:.1f}"
    return html.escape(str(v))


# (header, key) of the metrics table; recall dicts print as their values at 1 / 3 / 5 m or deg
TABLE_COLUMNS = (("setting", "setting"), ("n", "n"), ("median (m)", "loc_median_m"),
                 ("mean (m)", "loc_mean_m"), ("R@1/3/5 m", "loc_recall"),
                 ("ori. median (°)", "ori_median_deg"), ("ori. mean (°)", "ori_mean_deg"),
                 ("R@1/3/5°", "ori_recall"), ("lateral median (m)", "lateral_median_m"),
                 ("longitudinal median (m)", "longitudinal_median_m"),
                 ("initial pose median (m)", "init_loc_median_m"),
                 ("tile centre median (m)", "centre_loc_median_m"), ("samples/s", "fps"))


def metrics_table(doc: dict) -> str:
    """One row per evaluated setting (SPEC section 5 metrics), in a horizontally scrolling box
    so that a narrow window never cuts columns off."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h, _ in TABLE_COLUMNS)
    rows = "".join("<tr>" + "".join(f"<td>{_fmt(s.get(k))}</td>" for _, k in TABLE_COLUMNS)
                   + "</tr>" for s in doc["by_setting"])
    return f'<div class="scroll"><table class="metrics"><tr>{head}</tr>{rows}</table></div>'


def cdf_figures(run_dir: Path, split: str) -> str:
    p = run_dir / f"predictions-{split}.jsonl"
    if not p.is_file():
        return ""
    recs = read_predictions(p)
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    names = list(dict.fromkeys(r["setting"] for r in recs))
    for name in names:
        rs = [r for r in recs if r["setting"] == name]
        for ax, key in zip(axes, ("loc_err_m", "ori_err_deg")):
            e = np.sort([r[key] for r in rs])
            ax.step(np.concatenate([[0.0], e]), np.arange(len(e) + 1) / len(e), where="post",
                    label=name)
    rs = [r for r in recs if r["setting"] == names[0]]
    init = np.sort([np.hypot(r["init"]["x"] - r["true"]["x"], r["init"]["y"] - r["true"]["y"])
                    for r in rs])
    axes[0].step(np.concatenate([[0.0], init]), np.arange(len(init) + 1) / len(init),
                 where="post", color="grey",
                 linestyle="--", label=f"initial pose ({names[0]})")
    for ax, xl in zip(axes, ("localization error (m)", "orientation error (deg)")):
        ax.set_xlabel(xl)
        ax.set_ylabel("fraction below")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{split}: error CDFs per setting")
    fig.tight_layout()
    return _img(_png(fig), f"CDF {split}")


def _arrow(ax, uv, yaw, colour, label, length=10.0):
    ax.plot(uv[0], uv[1], "o", color=colour, ms=6, mec="black", label=label)
    ax.arrow(uv[0], uv[1], length * np.cos(yaw), -length * np.sin(yaw), color=colour,
             width=0.8, head_width=4, length_includes_head=True)


@torch.no_grad()
def sample_panels(run_dir: Path, split: str, n: int, match_m: float = 2.0) -> str:

    data = run_data(run_dir)
    if data is None:
        return "<p>No run.json: no sample panels.</p>"
    cfg, model, _, dev = load_run(run_dir)
    setting = cfg.eval.settings[0]
    ds = make_dataset(cfg.data, Path(data), split, noise=NoiseSetting(
        translation_m=setting.translation_noise_m, orientation_deg=setting.orientation_noise_deg),
        experiment_seed=cfg.eval.noise_seed, cache=None, mono=False,
        keys=EVAL_KEYS + ("ground_depth",))
    scfg = search_config(cfg.eval.search, setting)
    plt = _plt()
    out = []
    for i in range(min(n, len(ds))):
        b = collate([ds[i]]).to(dev)
        prep = model.prepare(b)
        res = localize(model, b, scfg)
        S, mpp, c = b.sat.shape[-1], b.sat_mpp, b.sat_center
        pts = prep.points_cam
        proj = {}
        for key, pose in (("pred", res.pose), ("true", b.pose_true)):
            w = to_world(pts, pose[:, None], b.cam_height)
            proj[key] = ortho_project(w[..., :2], c[:, None, None], S, mpp[:, None, None])[0, 0]
        pose_uv = {k: ortho_project(p[:, :2], c, S, mpp)[0].cpu().numpy()
                   for k, p in (("true", b.pose_true), ("init", b.pose_init),
                                ("pred", res.pose))}
        ok = (torch.linalg.norm(proj["pred"] - proj["true"], dim=-1) * mpp[0] < match_m).cpu()
        uv_sat = proj["pred"].cpu().numpy()
        g = b.ground[0].permute(1, 2, 0).cpu().numpy()
        Hg, Wg = g.shape[:2]
        nodes = prep.nodes.uv[0].cpu().numpy()
        scale = prep.nodes.scale.cpu().numpy()

        fig = plt.figure(figsize=(15, 7.5))
        ax = fig.add_subplot(2, 3, (1, 2))
        ax.imshow(g, extent=(0, Wg, Hg, 0))
        for l in range(4):
            m = scale == l
            ax.scatter(nodes[m, 0], nodes[m, 1], s=14, c=SCALE_COLOURS[l], edgecolors="white",
                       linewidths=0.5, label=f"stride {2 ** l} nodes")
        ax.set_title(f"{ds.ids[i]}: ground image and its {len(nodes)} nodes")
        ax.legend(fontsize=7, loc="lower right", ncol=4)
        ax.axis("off")

        ax = fig.add_subplot(2, 3, 3)
        ax.imshow(b.sat[0].permute(1, 2, 0).cpu().numpy(), extent=(0, S, S, 0))
        inside = (uv_sat >= 0).all(-1) & (uv_sat < S).all(-1)
        for good, col, lab in ((True, "#00c000", f"node within {match_m:g} m"),
                               (False, "#ff2020", "node off")):
            m = (ok.numpy() == good) & inside
            ax.scatter(uv_sat[m, 0], uv_sat[m, 1], s=9, c=col, label=lab)
        _arrow(ax, pose_uv["init"], float(b.pose_init[0, 2]), "#aaaaaa", "initial")
        _arrow(ax, pose_uv["true"], float(b.pose_true[0, 2]), "#1f77ff", "true")
        _arrow(ax, pose_uv["pred"], float(res.pose[0, 2]), "#ff9900", "predicted")
        err = float(torch.linalg.norm(res.pose[0, :2] - b.pose_true[0, :2]))
        ax.set_xlim(0, S)
        ax.set_ylim(S, 0)
        ax.set_title(f"satellite: error {err:.1f} m, {int(ok.sum())}/{len(ok)} nodes right",
                     fontsize=9)
        ax.legend(fontsize=6, loc="lower left")
        ax.axis("off")

        ax = fig.add_subplot(2, 3, 4)
        smap = res.score_map[0].cpu().numpy()                    # (nx, nx, nyaw)
        k = np.unravel_index(np.argmax(smap), smap.shape)[2]
        r = scfg.max_xy_m
        h = r / max(1, smap.shape[0] - 1)        # half a grid step: cells centred on the grid
        ax.imshow(smap[:, :, k].T, origin="lower", extent=(-r - h, r + h, -r - h, r + h),
                  cmap="viridis")
        t = (b.pose_true[0, :2] - b.pose_init[0, :2]).cpu().numpy()
        pd = (res.pose[0, :2] - b.pose_init[0, :2]).cpu().numpy()
        ax.plot(t[0], t[1], "o", color="#1f77ff", mec="white", label="true")
        ax.plot(pd[0], pd[1], "x", color="#ff9900", ms=9, mew=2, label="predicted")
        lim = max(r + h, float(np.abs(np.concatenate([t, pd])).max()) + 1)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_xlabel("x - initial x (m)")
        ax.set_ylabel("y - initial y (m)")
        ax.set_title(f"score map over (x, y) at the best yaw ({setting.search} "
                     f"{'coarse level' if setting.search == 'c2f' else 'grid'})", fontsize=9)
        ax.legend(fontsize=7)

        true_d = b.ground_depth[0, 0].cpu().numpy()
        pred_d = prep.ground.depth[0][0, 0].cpu().numpy()
        vmax = float(np.percentile(true_d[true_d > 0], 95)) if (true_d > 0).any() else 100
        ax = fig.add_subplot(2, 3, 5)
        both = np.concatenate([pred_d, np.where(true_d > 0, true_d, np.nan)], 0)
        ax.imshow(both, cmap="magma_r", vmin=0, vmax=vmax, extent=(0, Wg, 2 * Hg, 0))
        ax.axhline(Hg, color="white")
        ax.set_title("depth: predicted (top) vs true (bottom), m", fontsize=9)
        ax.axis("off")
        ax = fig.add_subplot(2, 3, 6)
        u = np.clip(nodes[:, 0].astype(int), 0, Wg - 1)
        v = np.clip(nodes[:, 1].astype(int), 0, Hg - 1)
        td = true_d[v, u]
        nd = prep.nodes.depth[0].cpu().numpy()
        m = td > 0
        ax.scatter(td[m], nd[m], s=10, c=[SCALE_COLOURS[s] for s in scale[m]])
        lim = [1, max(100.0, float(td.max()) if m.any() else 100)]
        ax.plot(lim, lim, "k--", lw=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("true depth at node (m)")
        ax.set_ylabel("predicted node depth (m)")
        ax.set_title("node depth (colour = scale)", fontsize=9)
        fig.tight_layout()
        out.append(_img(_png(fig), ds.ids[i]))
    return "\n".join(out)


CSS = ("body{font-family:sans-serif;margin:2em;max-width:1500px}table{border-collapse:collapse;"
       "font-size:12px;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 6px}"
       "th{background:#f0f0f0}td{text-align:right;white-space:nowrap}"
       "td:first-child{text-align:left}.scroll{overflow-x:auto;max-width:100%}"
       "img{max-width:100%;display:block;margin:1em 0}")


def run_section(run_dir: Path, split: str | None, n_samples: int) -> str:
    parts = []
    files = sorted(run_dir.glob("metrics-*.json"))
    splits = [f.stem[len("metrics-"):] for f in files]
    if split is not None:
        splits = [s for s in splits if s == split] or [split]
    cfg_path = run_dir / "config.json"
    if cfg_path.is_file():
        cfg = json.loads(cfg_path.read_text())
        parts.append(f"<p>supervision <b>{cfg['loss']['supervision']}</b>, backbone "
                     f"{cfg['model']['backbone']}, ground {cfg['data']['ground_size']}, "
                     f"satellite {cfg['data']['sat_size']} px, N = {cfg['model']['num_nodes']}"
                     f"</p>")
    log = run_dir / "train_log.jsonl"
    if log.is_file():
        recs = [json.loads(l) for l in log.read_text().splitlines() if l.strip()]
        if recs:
            plt = _plt()
            fig, ax = plt.subplots(figsize=(7, 3))
            ax.plot([r["step"] for r in recs], [r["loss"] for r in recs], lw=0.8)
            ax.set_xlabel("step")
            ax.set_ylabel("training loss")
            ax.grid(alpha=0.3)
            fig.tight_layout()
            parts.append(_img(_png(fig), "loss"))
    for sp in splits:
        f = run_dir / f"metrics-{sp}.json"
        if not f.is_file():
            continue
        parts.append(f"<h2>{html.escape(sp)}</h2>")
        parts.append(metrics_table(json.loads(f.read_text())))
        parts.append(cdf_figures(run_dir, sp))
    if n_samples > 0 and splits:
        parts.append(f"<h2>samples of {html.escape(splits[0])}</h2>")
        parts.append(sample_panels(run_dir, splits[0], n_samples))
    return "\n".join(parts)


def _md_tables(md: str) -> str:
    """results.md to HTML: headings, table rows and bullets (the subset results.md uses)."""
    out, in_table = [], False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= set("-") for c in cells):
                continue
            if not in_table:
                out.append("<table>")
                in_table = True
                out.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cells) + "</tr>")
            else:
                out.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        if line.startswith("## "):
            out.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("# "):
            out.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("- "):
            out.append(f"<p>• {html.escape(line[2:])}</p>")
        elif line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
    if in_table:
        out.append("</table>")
    return "\n".join(out)


def write_report(target: str | Path, out: str | Path, split: str | None = None,
                 n_samples: int = 3) -> Path:
    target, out = Path(target), Path(out)
    if (target / "results.json").is_file():
        body = [_md_tables((target / "results.md").read_text())] if \
            (target / "results.md").is_file() else []
        for p in sorted((target / "plots").glob("*.png")):
            body.append(_img(base64.b64encode(p.read_bytes()).decode(), p.name))
        rows = json.loads((target / "results.json").read_text())["rows"]
        if rows and n_samples > 0:
            first = Path(rows[0]["run_dir"])
            body.append(f"<h1>run {html.escape(rows[0]['name'])}</h1>")
            body.append(run_section(first, split, n_samples))
        title = f"experiment {target.name}"
    elif (target / "config.json").is_file():
        body = [f"<h1>run {html.escape(target.name)}</h1>",
                f"<p class='path'>{html.escape(str(target.resolve()))}</p>",
                run_section(target, split, n_samples)]
        title = f"run {target.name}"
    else:
        raise ConfigError(f"{target}: neither a run folder (config.json) nor an experiment "
                          f"folder (results.json).")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>"
                   f"{html.escape(title)}</title><style>{CSS}</style></head><body>"
                   + "\n".join(body) + "</body></html>")
    return out
