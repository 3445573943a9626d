"""The pictures and the page of a ``binpick bench`` report (:mod:`binpick.bench`).

- ``maps.png``: the input maps of the first scene, like the paper's Fig. 3;
- ``steps.png``: one target region's recognition step by step, like its Fig. 4: the target
  and its brother regions, the edge search at the places and directions the tree predicts,
  the determined attitude with the world model's obstacles, and every recognised part;
- ``accuracy.png``: per part, how many detections survive each stage, and AR;
- ``errors.png``: histograms of the pose errors;
- ``picks.png``: the pick outcomes; ``picks-seen.png``: each pick as the policy saw and planned it.

``index.html`` shows them with the numbers, settings and versions. Display only: nothing
here feeds a number of the report.
"""

import html
import logging

import numpy as np

log = logging.getLogger(__name__)

FIGURES = ("maps.png", "steps.png", "accuracy.png", "errors.png", "picks.png", "picks-seen.png")
ZOOM = 320  # pixels of a zoomed panel of steps.png


def write_figures(report, kept, folder, *, progress=None):
    """Write the figures (module docstring) into ``folder``; ``kept`` holds, per part, its
    first scene with its maps, recognition, poses and scores (:func:`binpick.bench.run_bench`).
    Returns ``{figure name: caption}`` of those written."""
    from sim.preview import write_png

    say = progress or (lambda text: None)
    out = {}
    first = next(iter(kept.values()), None)
    if first is not None:
        from vision.figures import maps_sheet

        say("maps.png")
        write_png(folder / "maps.png", maps_sheet(first["scene"].images[0], first["maps"], first["scene"].truths[0]))
        s = first["scene"]
        out["maps.png"] = (f"The input maps of {first['part'].name} seed {s.recipe.seed} (camera 0), like the paper's "
                           "Fig. 3: the mean of the three images, the needle map (photometric stereo) as needles and "
                           "as colours, the binary map, its regions, the edge map, the stereo depth beside the true "
                           "depth, and the needle and depth errors against ground truth.")
        say("steps.png")
        caption = steps_figure(first, folder / "steps.png")
        if caption:
            out["steps.png"] = caption
    say("charts")
    import matplotlib

    matplotlib.use("Agg")
    if report["recognition"]:
        accuracy_chart(report, folder / "accuracy.png")
        out["accuracy.png"] = ("Per part. Left: the targets (instances at least 0.5 visible) and how many of them "
                               "a correct detection (MSSD under 0.1 of the diameter) came from; the detections, "
                               "those whose region came from a part (not the bin), and the correct ones, at any "
                               "visibility (one part may be detected twice). Middle: the share of detections from "
                               "instances at least 0.7 visible whose representative attitude was right, from the "
                               "tree alone and after the verification, and the share of each scene's five "
                               "best-scored detections that are correct. Right: recall as BOP defines it (AR, and its "
                               "three parts), and ADD(-S).")
        if any(s.get("errors") for s in report["scenes"]):
            errors_chart(report, folder / "errors.png")
            out["errors.png"] = ("The pose errors of every detection from a part, against the instance its region "
                                 "came from: rotation (through the part's symmetries), translation, and MSSD over the "
                                 "diameter (the dashed line: 0.1, where a pose counts as correct).")
    if report["picking"]:
        picks_chart(report, folder / "picks.png")
        out["picks.png"] = ("The vision policy's picks in the Gymnasium env, per part: how each attempt ended "
                            "(picked, or why not), on the pile of the first scene.")
        name = next(iter(report["picking"]))
        if kept.get(name, {}).get("picks_seen"):
            say("picks-seen.png")
            picks_picture(kept[name], report["picking"][name]["steps"], folder / "picks-seen.png")
            out["picks-seen.png"] = (f"The picks of {name} as the vision policy made them: camera 0's image under "
                                     "light 0 as the policy saw it before each pick (the bin rendered again after "
                                     "every pick), the recognised target's silhouette at its recognised pose (green) "
                                     "and the planned suction approach to the contact point (red arrow), titled with "
                                     "how the pick ended; 'from the maps' where no recognised part gave a plan.")
    return out


# -- Fig. 4 -------------------------------------------------------------------------
def steps_figure(first, path):
    """Draw the recognition of the first scene's best-scored detection step by step (module
    docstring) at ``path``; returns its caption, or None when nothing was detected."""
    import cv2

    from sim.contact_sheet import exposure, label, tone_map
    from sim.preview import write_png
    from sim.score import distance_image
    from vision.edge_distribution import edges_found
    from vision.figures import recognition_picture
    from vision.recognize import Model, Reading, SceneRegions, brothers_of, candidate_regions, reading

    scene, maps, rec, part, tree = first["scene"], first["maps"], first["recognition"], first["part"], first["tree"]
    if not rec.detections:
        return None
    cam = scene.cameras[0]
    det = rec.detections[0]
    model = Model(tree, part)
    regions = SceneRegions(maps, cam)
    candidates, _, _ = candidate_regions(regions, tree, part, scene.recipe.bin)
    brothers = brothers_of(regions, det.region, candidates, model.span)
    r = reading(model, regions, det.region, brothers)
    if not isinstance(r, Reading):
        return None
    view = r.view
    base = tone_map(scene.images[0].mean(axis=0), exposure(scene.images[0]))
    dim = (base * 0.55).astype(np.uint8)
    labels = np.asarray(maps.labels)

    # (a) target and brothers
    a = dim.copy()
    for b in r.brothers:
        a[labels == b] = (0.5 * a[labels == b] + 0.5 * np.array([60, 200, 255])).astype(np.uint8)
    a[labels == r.label] = (0.4 * a[labels == r.label] + 0.6 * np.array([255, 150, 40])).astype(np.uint8)

    # (b) the edge search for the chosen rotation and its other end, with the recognizer's supports
    b_img = dim.copy()
    b_img[maps.edges.edges] = (110, 110, 110)
    c = r.candidates[r.chosen]
    other = [j for j, o in enumerate(r.candidates) if o.region is c.region and j != r.chosen
             and abs(np.angle(np.exp(1j * (o.axis - c.axis - np.pi)))) < 1e-6][:1]
    measured = r.how.get("edge_supports")  # None: the attitude's choice took no edge vote
    support = {}
    for k in [r.chosen] + other:
        cand, chosen = r.candidates[k], k == r.chosen
        if measured is not None:
            support[chosen] = measured[k]
        dist = cand.region.edges.nearest(cand.R_cam_obj.T @ np.array([0.0, 0.0, -1.0]))
        if not len(dist):
            continue
        uv, lines, found = edges_found(maps.edges.edges, maps.edges.direction, dist, view.centroid,
                                       view.mean_normal, view.pixel, cand.axis)
        for (u, v), t, ok in zip(uv, lines, found):
            d = 3.0 * np.array([np.cos(t), np.sin(t)])
            colour = ((60, 230, 60) if ok else (240, 60, 60)) if chosen else ((120, 160, 255) if ok else (90, 90, 200))
            cv2.line(b_img, (int(round(u - d[0])), int(round(v - d[1]))), (int(round(u + d[0])), int(round(v + d[1]))),
                     colour, 1, cv2.LINE_AA)
    tip = view.centroid + 25 * np.array([np.cos(c.axis), np.sin(c.axis)])
    cv2.arrowedLine(b_img, tuple(int(x) for x in np.round(view.centroid)), tuple(int(x) for x in np.round(tip)),
                    (255, 220, 60), 1, cv2.LINE_AA, tipLength=0.3)
    if measured is None:
        b_title = "(b) predicted edges (the choice took no edge vote)"
    else:
        b_title = "(b) edge search: " + ", ".join(
            f"{'chosen' if k else 'other end'} " + ("not searched" if v is None else f"{100 * v:.0f}%")
            for k, v in sorted(support.items(), reverse=True))

    # (c) the determined attitude and the obstacles around it
    c_img = dim.copy()
    silhouette = distance_image(part, det.T_cam_obj, cam) > 0
    c_img[silhouette] = (0.45 * c_img[silhouette] + 0.55 * np.array([60, 220, 60])).astype(np.uint8)
    for prism in rec.obstacles.get(0, []):
        xy = np.asarray(prism["footprint_xy"])
        for z in (prism["z_min"], prism["z_max"]):
            uv, _ = cam.project(np.c_[xy, np.full(len(xy), z)])
            cv2.polylines(c_img, [np.round(uv).astype(np.int32)], True, (230, 80, 230), 1, cv2.LINE_AA)

    # (d) every recognised part
    right = {d["detection"]: d.get("correct") for d in first["scores"]["detections"]}
    dets = first["doc"]["detections"]
    d_img = recognition_picture(base, [distance_image(part, np.asarray(d["T_cam_obj"]), cam) > 0 for d in dets],
                                correct=[right.get(k) for k in range(len(dets))],
                                scores=[float(d["score"]) for d in dets])

    span_px = model.span / max(view.pixel, 1e-6)
    box = _crop_box(view.centroid, max(48.0, 0.9 * span_px), base.shape)
    row = next((d for d in first["scores"]["detections"] if d["detection"] == 0), {})
    att = f"S{det.attitude + 1}" + ("" if det.tree_attitude in (-1, det.attitude)
                                    else f" (tree: S{det.tree_attitude + 1})")
    err = (f"; against the truth: {row['rotation_error_deg']:.1f} deg, {row['translation_error_mm']:.1f} mm"
           if "rotation_error_deg" in row else "")
    panels = [label(_zoom(a, box), f"(a) target {r.label} and {len(r.brothers)} brother(s)"),
              label(_zoom(b_img, box), b_title),
              label(_zoom(c_img, box), f"(c) {att}, {len(rec.obstacles.get(0, []))} obstacle prisms"),
              label(_fit(d_img, ZOOM), f"(d) {len(dets)} recognised, best first")]
    write_png(path, np.concatenate(panels, axis=1))
    return (f"One target region's recognition, like the paper's Fig. 4: the best-scored detection of {part.name} "
            f"seed {scene.recipe.seed}. (a) The target region (orange) and the regions offered as its brothers "
            f"(blue). {trace_text(det.trace)} "
            "(b) The edge search (rule A6): the work "
            "model's prominent edges predicted at their places and directions for the chosen rotation (green found on "
            "the edge map, red not) and for the other end of the region's axis (blue), over the edge map (grey); the "
            "arrow is the region's axis as the rotation puts it. The title gives the supports the recognizer "
            "measured ('not searched': too few prominent edges to count). (c) The determined attitude after the "
            "verification "
            f"({att}{err}): the part's predicted silhouette (green) and the world model's obstacles around it (the "
            "paper's dodecagonal prisms, bottom and top outlines, magenta). (d) Every recognised part, best first "
            "with its score: green right (MSSD under 0.1 of the diameter), red wrong.")


def trace_text(trace):
    """``str``: a detection's trace through the tree (``vision.recognize``), in words."""
    said = []
    for t in trace:
        if t.get("node") == "split":
            value = "not measured" if t.get("value") is None else f"{t['value']:.3g}"
            said.append(f"{t['rule']} sent it {t.get('went') or 'on'} its threshold ({value} against "
                        f"{t['threshold']:.3g})")
        elif t.get("node") == "compare" and t.get("went"):
            said.append(f"{t['rule']} sent it {t['went']}")
        elif t.get("node") == "leaf":
            said.append(f"it reached the leaf {' '.join(t['attitudes'])}")
        elif t.get("node") == "ambiguous":
            said.append(f"it reached a leaf the tree cannot separate ({' '.join(t['attitudes'])})")
        elif t.get("node") == "guess":
            scores = ", ".join(f"{k} {v:.2f}" for k, v in t["scores"].items() if v is not None)
            said.append(f"{t['rule']}'s edge supports ({scores}) chose {t['chose']} without a decisive margin")
        elif t.get("step") == "determination":
            said.append(f"the direction and rotation came from {t['rule']} and the attitude's choice "
                        f"{t['way']} among {t['candidates']} candidates")
        elif t.get("step") == "verification":
            whose = "the tree's answer" if t.get("kept_tree") else "not the tree's answer"
            score = "" if t.get("score") is None else f", verification score {t['score']:.2f}"
            if t.get("runner_up") is not None:
                score += f", runner-up {t['runner_up']:.2f}"
            said.append(f"the verification ({t['mode']}) tried {t['hypotheses']} hypotheses and kept "
                        f"{t['chosen_attitude']} ({whose}){score}")
        elif t.get("step") == "refinement":
            said.append("the pose was refined on the region's points")
    return ("Its trace: " + "; ".join(said) + ".") if said else ""


def _crop_box(centre, half, shape):
    H, W = shape[:2]
    half = int(min(half, H / 2, W / 2))
    u0 = int(np.clip(round(centre[0]) - half, 0, W - 2 * half))
    v0 = int(np.clip(round(centre[1]) - half, 0, H - 2 * half))
    return u0, v0, 2 * half


def _zoom(img, box):
    import cv2

    u0, v0, size = box
    return cv2.resize(img[v0:v0 + size, u0:u0 + size], (ZOOM, ZOOM), interpolation=cv2.INTER_NEAREST)


def _fit(img, height):
    import cv2

    h, w = img.shape[:2]
    return cv2.resize(img, (round(w * height / h), height), interpolation=cv2.INTER_AREA)


def picks_picture(first, steps, path, *, width=ZOOM):
    """Draw each pick as the policy saw and planned it (``first["picks_seen"]``, recorded by
    :mod:`binpick.bench`) beside how it ended (``steps``) at ``path``."""
    import cv2

    from sim.contact_sheet import exposure, label, tone_map
    from sim.preview import write_png
    from sim.score import distance_image

    part = first["part"]
    tiles = []
    for k, (seen, step) in enumerate(zip(first["picks_seen"], steps)):
        cam, images = seen["camera"], seen["images"]
        img = tone_map(images[0], exposure([images]))
        if seen["target"] is not None:
            T_cam_obj = cam.T_cam_world @ np.asarray(seen["target"]["T_world_obj"])
            mask = (distance_image(part, T_cam_obj, cam) > 0).astype(np.uint8)
            contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(img, contours, -1, (60, 220, 60), 1, cv2.LINE_AA)
        pick = seen["pick"]
        (u0, v0), (u1, v1) = cam.project(np.stack([pick.point - 0.04 * pick.approach, pick.point]))[0]
        cv2.arrowedLine(img, (int(round(u0)), int(round(v0))), (int(round(u1)), int(round(v1))), (230, 40, 40), 2,
                        cv2.LINE_AA, tipLength=0.3)
        how = seen.get("source") or ("planned" if seen["planned"] else "from the maps")
        tiles.append(label(_fit(img, round(width * img.shape[0] / img.shape[1])), f"pick {k + 1}: {step['reason']} "
                                                                                  f"({how})"))
    write_png(path, np.concatenate(tiles, axis=1))


# -- charts -------------------------------------------------------------------------
def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)


def accuracy_chart(report, path):
    import matplotlib.pyplot as plt

    rec = report["recognition"]
    names = list(rec)
    width = 0.8 / len(names)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), gridspec_kw={"width_ratios": [4, 4, 5]})
    panels = [
        (axes[0], [("targets", "targets"), ("found", "targets\nfound"), ("detections", "detections"),
                   ("from_a_part", "detections\nfrom a part"), ("correct", "detections\ncorrect")],
         "instances and detections", None),
        (axes[1], [("tree_attitude_right", "attitude right\n(tree)"), ("attitude_right", "attitude right\n(verified)"),
                   ("top5_correct", "top-5\ncorrect")], "shares (dashed: issue 6's 95%)", 0.95),
        (axes[2], [("AR", "AR"), ("AR_MSSD", "MSSD"), ("AR_MSPD", "MSPD"), ("AR_VSD", "VSD"), ("ADD_recall", "ADD"),
                   ("ADD-S_recall", "ADD-S")], "recall (dashed: issue 6's AR 0.75)", 0.75)]
    for ax, keys, title, target in panels:
        for k, name in enumerate(names):
            vals = [rec[name][key] for key, _ in keys]
            x = np.arange(len(keys)) + k * width
            ax.bar(x, [v or 0 for v in vals], width, label=name)
            for xi, v in zip(x, vals):
                if v is not None:
                    ax.text(xi, v, str(v) if isinstance(v, int) else f"{v:.2f}", ha="center", va="bottom", fontsize=7)
        ax.set_xticks(np.arange(len(keys)) + 0.4 - width / 2)
        ax.set_xticklabels([t for _, t in keys], fontsize=7)
        ax.set_title(title, fontsize=10)
        if target is not None:
            ax.set_ylim(0, 1.08)
            ax.axhline(target, color="grey", ls="--", lw=0.8)
    axes[0].set_ylabel("detections / instances")
    axes[2].legend(fontsize=8, loc="lower right")
    _save(fig, path)


def errors_chart(report, path):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    for name, r in report["recognition"].items():
        errs = [e for s in report["scenes"] if s["part"] == name for e in s.get("errors", [])]
        d = r["diameter_mm"]
        for ax, key, scale, bins in ((axes[0], "rotation_error_deg", 1.0, np.linspace(0, 180, 37)),
                                     (axes[1], "translation_error_mm", 1.0, np.linspace(0, 60, 31)),
                                     (axes[2], "mssd_mm", 1.0 / d, np.linspace(0, 1.0, 41))):
            x = np.clip([e[key] * scale for e in errs if e.get(key) is not None], 0, bins[-1])
            ax.hist(x, bins=bins, alpha=0.6, label=f"{name} ({len(x)})")
    for ax, title in zip(axes, ("rotation error, deg", "translation error, mm (clipped at 60)",
                                "MSSD / diameter (clipped at 1)")):
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("detections")
    axes[2].axvline(0.1, color="k", ls="--", lw=0.8)
    axes[0].legend(fontsize=8)
    _save(fig, path)


REASON_COLOURS = {"picked": "#3a3", "no_seal": "#d83", "nothing_there": "#888", "slipped": "#c5c",
                  "collision": "#c33", "lifted_two": "#36c"}


def picks_chart(report, path):
    import matplotlib.pyplot as plt

    picking = report["picking"]
    fig, ax = plt.subplots(figsize=(8, 1.4 + 0.45 * len(picking)))
    for k, (name, p) in enumerate(picking.items()):
        left = 0
        for reason, n in sorted(p["reasons"].items(), key=lambda kv: (kv[0] != "picked", kv[0])):
            ax.barh(k, n, left=left, color=REASON_COLOURS.get(reason, "#555"), label=reason)
            ax.text(left + n / 2, k, f"{reason} {n}", ha="center", va="center", fontsize=8, color="white")
            left += n
    ax.set_yticks(range(len(picking)))
    ax.set_yticklabels(list(picking))
    ax.set_xlabel("pick attempts")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_title("vision policy: how each pick ended", fontsize=10)
    _save(fig, path)


# -- the page -----------------------------------------------------------------------
def _f(x, fmt=".3f"):
    return "-" if x is None else format(x, fmt)


def _pct(x):
    return "-" if x is None else f"{100 * x:.0f}%"


def summary_rows(report):
    """``(header, rows)``: the report's one table, per part (also printed by ``binpick bench``)."""
    from sim.score import outcomes_text

    header = ["part", "scenes", "targets", "AR", "MSSD", "MSPD", "VSD", "attitude right", "top-5 correct",
              "found / wrong pose / not read / outside regions / not tried", "s / scene", "picks", "failures"]
    rows = []
    for name, r in report["recognition"].items():
        p = report["picking"].get(name)
        picks = f"{p['successes']}/{p['attempts']}" if p else "-"
        fails = ", ".join(f"{k} {v}" for k, v in sorted(p["reasons"].items()) if k != "picked") if p else "-"
        rows.append([name, str(r["scenes"]), str(r["targets"]), _f(r["AR"]), _f(r["AR_MSSD"]), _f(r["AR_MSPD"]),
                     _f(r["AR_VSD"]), f"{_pct(r['attitude_right'])} of {r['attitude_count']}", _pct(r["top5_correct"]),
                     outcomes_text(r.get("outcomes")), _f(r["recognition_s_mean"], ".1f"), picks, fails or "none"])
    return header, rows


def _table(header, rows):
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


CSS = """body{font:15px/1.45 system-ui,sans-serif;max-width:1180px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.6em 0;font-size:13px}
td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}
th{background:#f2f2f2}td:first-child,th:first-child{text-align:left}img{max-width:100%;border:1px solid #ddd}
figure{margin:1.4em 0}figcaption{font-size:13px;color:#444;max-width:1000px}code{background:#f4f4f4;padding:0 3px}
.small{font-size:13px;color:#555}"""


def write_index(report, path):
    """Write the report's page (module docstring) at ``path``."""
    from scenes.files import atomic_write_text

    s, m = report["settings"], report["machine"]
    header, rows = summary_rows(report)
    parts = ", ".join(report["parts"])
    t = report["timings"]
    figures = "".join(f'<figure><img src="figures/{html.escape(name)}" alt="{html.escape(name)}">'
                      f"<figcaption>{html.escape(caption)}</figcaption></figure>"
                      for name, caption in report.get("figures", {}).items())
    scenes = _table(["scene", "parts", "seen", "regions", "bin regions", "detections", "targets", "AR", "render s",
                     "maps s", "recognition s"],
                    [[f"{x['part']} seed {x['seed']}", x["instances"], x["seen"], x["regions"], x["bin_regions"],
                      x["detections"], x["targets"], _f(x["AR"]), _f(x["render_s"], ".0f") if x["render_s"] else
                      "cached", _f(x["maps_s"], ".1f"), _f(x["recognition_s"], ".1f")] for x in report["scenes"]])
    settings = _table(["setting", "value"], [[k, json_text(v)] for k, v in s.items() if k != "extra"])
    versions = _table(["", ""], [[k, v] for k, v in m.items()] + [["Mitsuba variant", report["renderer"]]])
    text = f"""<!doctype html><html><head><meta charset="utf-8"><title>binpick bench: {html.escape(parts)}</title>
<style>{CSS}</style></head><body>
<h1>binpick bench: {html.escape(parts)}</h1>
<p class="small">{html.escape(report['created'])} on {html.escape(str(m['cpu']))} ({m['cores']} cores);
{report['seconds']:.0f} s in all (scenes {t.get('scenes_s', 0):.0f} s, recognition {t.get('recognition_s', 0):.0f} s,
picking {t.get('picking_s', 0):.0f} s).</p>
<p>What ran: {s['scenes']} bin(s) of {s['count']} parts per part (seeds {s['seed']}..{s['seed'] + s['scenes'] - 1}) in a
{' x '.join(f'{x * 1000:.0f}' for x in s['bin'])} mm bin, dropped by pybullet and path traced by Mitsuba at
<code>{html.escape(s['quality'])}</code> quality: two cameras, each under three lights in turn. From camera 0's images
the vision stack computed the needle, binary, edge and depth maps; each part's interpretation tree (compiled from its
CAD model) read every candidate region (the <code>{html.escape(s['strategy'])}</code> strategy, verification
<code>{html.escape(s['verify'])}</code>), and the poses were scored against the exact ground truth as BOP scores them.
Then the vision policy tried {s['picks']} picks per part in the Gymnasium env (<code>{html.escape(s['gripper'])}</code>,
images at <code>{html.escape(s['pick_quality'])}</code>).</p>
<h2>Numbers</h2>{_table(header, rows)}
<p class="small">AR: BOP's Average Recall, the mean of those under MSSD, MSPD and VSD, over the instances at least 0.5
visible. Attitude right: the representative attitude (the tree's class of the viewer direction) right after the
verification, for detections from instances at least 0.7 visible. Top-5 correct: the share of each scene's five
best-scored detections whose pose is within 0.1 of the part's diameter (MSSD). Found / wrong pose / not read / outside
regions / not tried: the targets (at least 0.5 visible) with a correct detection from their region; with detections,
none correct; with a region read and refused; with under a tenth of their visible pixels in the binary map's regions;
in regions none of which was read as their own (merged with a neighbour's, too small, explained by another detection,
taken for the bin). s / scene: recognising every candidate region (the maps apart). Picks: successful of attempted
(lifted 10 cm and held 1 s, nothing else lifted).</p>
<h2>Pictures</h2>{figures}
<h2>Scenes</h2>{scenes}
<p class="small">Scenes are kept in <code>{html.escape(report['work'])}</code>; each scene's poses are in
<code>poses/</code> (score one again with <code>binpick score SCENE --poses poses/FILE.json</code>) and its full scores
in <code>scores/</code>. Compare two runs with <code>binpick bench --compare A/report.json B/report.json</code>.</p>
<h2>Settings</h2>{settings}<h2>Machine and versions</h2>{versions}
</body></html>
"""
    atomic_write_text(path, text)


def json_text(value):
    import json

    return json.dumps(value) if not isinstance(value, str) else value
