#!/usr/bin/env python3
"""Golden COCO bbox evaluations from pycocotools, for crates/eval/tests/golden.rs.

    pip install numpy pycocotools==2.0.10
    python3 oracles/eval/make_golden.py      # from the repository root

Each case is a pair gt.json / dt.json in crates/eval/tests/golden/CASE/ and expected.json with
pycocotools' 12 stats and AP@0.5 per category (mean of precision[0, :, k, 0, -1] over defined
recall thresholds, -1 when none). Cases: random sets with crowd regions, images without ground
truth, images without detections, many classes, more than 100 detections on an image, tied
scores, a category with no ground truth, and detections of categories the ground truth does not
list at all (pycocotools evaluates the ground truth's categories and leaves those out).
"""
import contextlib
import io
import json
import os

import numpy as np
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

OUT = "crates/eval/tests/golden"


def make_case(rng, n_images, n_cats, dets_per_image, crowd_rate=0.05, empty_gt_rate=0.1,
              tie_scores=False, extra_cat=False, foreign_cats=()):
    images, anns, dets = [], [], []
    cats = [{"id": c + 1, "name": f"class_{c + 1}"} for c in range(n_cats)]
    if extra_cat:
        cats.append({"id": n_cats + 1, "name": "never_in_gt"})
    aid = 1
    for i in range(n_images):
        iid = 1000 + 3 * i  # non-contiguous ids
        images.append({"id": iid, "file_name": f"{iid}.png", "width": 640, "height": 480})
        n_gt = 0 if rng.random() < empty_gt_rate else int(rng.integers(1, 6))
        boxes = []
        for _ in range(n_gt):
            w, h = rng.uniform(8, 200), rng.uniform(8, 200)
            x, y = rng.uniform(0, 640 - w), rng.uniform(0, 480 - h)
            c = int(rng.integers(1, n_cats + 1))
            crowd = int(rng.random() < crowd_rate)
            anns.append({"id": aid, "image_id": iid, "category_id": c, "bbox": [x, y, w, h],
                         "area": w * h, "iscrowd": crowd})
            aid += 1
            boxes.append((x, y, w, h, c))
        for _ in range(dets_per_image):
            if boxes and rng.random() < 0.6:
                x, y, w, h, c = boxes[int(rng.integers(len(boxes)))]
                j = rng.normal(0, 0.15, 4) * np.array([w, h, w, h])
                x, y, w, h = x + j[0], y + j[1], max(1.0, w + j[2]), max(1.0, h + j[3])
                if rng.random() < 0.15:
                    c = int(rng.integers(1, n_cats + 1))
            else:
                w, h = rng.uniform(8, 150), rng.uniform(8, 150)
                x, y = rng.uniform(0, 640 - w), rng.uniform(0, 480 - h)
                c = int(rng.integers(1, n_cats + 1 + int(extra_cat)))
            if foreign_cats and rng.random() < 0.3:
                c = int(foreign_cats[int(rng.integers(len(foreign_cats)))])
            score = round(float(rng.random()), 1) if tie_scores else float(rng.random())
            dets.append({"image_id": iid, "category_id": c, "bbox": [float(x), float(y), float(w), float(h)],
                         "score": score})
    return {"images": images, "annotations": anns, "categories": cats}, dets


def evaluate(gt_path, dt_path):
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(gt_path)
        # pycocotools 2.0.10's loadRes copies the optional `info` field.
        gt.dataset.setdefault("info", {})
        dt = gt.loadRes(dt_path)
        ev = COCOeval(gt, dt, "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    prec = ev.eval["precision"]
    names = {c["id"]: c["name"] for c in gt.dataset["categories"]}
    ap50 = {}
    for k, cid in enumerate(ev.params.catIds):
        p = prec[0, :, k, 0, -1]
        p = p[p > -1]
        ap50[names[cid]] = float(np.mean(p)) if p.size else -1.0
    return [float(s) for s in ev.stats], ap50


def main():
    rng = np.random.default_rng(2026)
    cases = {
        "small_mixed": dict(n_images=40, n_cats=3, dets_per_image=6),
        "many_classes": dict(n_images=120, n_cats=25, dets_per_image=8),
        "crowded_and_empty": dict(n_images=60, n_cats=4, dets_per_image=5, crowd_rate=0.3, empty_gt_rate=0.4),
        "over_max_dets": dict(n_images=8, n_cats=2, dets_per_image=140),
        "tied_scores": dict(n_images=50, n_cats=3, dets_per_image=10, tie_scores=True),
        "category_without_gt": dict(n_images=30, n_cats=3, dets_per_image=6, extra_cat=True),
        "categories_not_in_gt": dict(n_images=30, n_cats=3, dets_per_image=6, foreign_cats=(7, 12)),
    }
    for name, kw in cases.items():
        d = os.path.join(OUT, name)
        os.makedirs(d, exist_ok=True)
        gt, dets = make_case(rng, **kw)
        with open(os.path.join(d, "gt.json"), "w") as f:
            json.dump(gt, f)
        with open(os.path.join(d, "dt.json"), "w") as f:
            json.dump(dets, f)
        stats, ap50 = evaluate(os.path.join(d, "gt.json"), os.path.join(d, "dt.json"))
        cat_ids = {c["id"] for c in gt["categories"]}
        left_out = sum(1 for x in dets if x["category_id"] not in cat_ids)
        with open(os.path.join(d, "expected.json"), "w") as f:
            json.dump({"stats": stats, "ap50_per_class": ap50,
                       "detections_of_other_categories": left_out}, f, indent=1)
        print(name, "mAP %.4f AP50 %.4f" % (stats[0], stats[1]))


if __name__ == "__main__":
    main()
