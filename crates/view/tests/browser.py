#!/usr/bin/env python3
"""Watches socialteach's live view in Debian's Chromium (headless), driven by Selenium
through chromedriver, while a session is replayed into the loop.

Prints "ready" once the page is loaded; then, every 50 ms, reads what the page shows
(`window.seenStates`, the last snapshot it drew, the panel's texts). At the first frame with a
collected box drawn it takes a screenshot and samples the pixels on the collected box's and the
teacher box's top edges. Stops when no new frame has come for QUIET seconds (the loop ended)
or after LIMIT seconds. Writes what it saw as JSON and the screenshots as PNG.

    browser.py URL OUT.json SHOTS_DIR [--quiet 6] [--limit 240]
"""
import argparse
import json
import time
from pathlib import Path

from PIL import Image
from selenium import webdriver
from selenium.webdriver.chrome.options import Options
from selenium.webdriver.chrome.service import Service


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("url")
    ap.add_argument("out")
    ap.add_argument("shots")
    ap.add_argument("--quiet", type=float, default=6.0)
    ap.add_argument("--limit", type=float, default=240.0)
    a = ap.parse_args()
    shots = Path(a.shots)
    shots.mkdir(parents=True, exist_ok=True)
    o = Options()
    o.binary_location = "/usr/bin/chromium"
    for arg in ["--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1280,1000",
                "--force-device-scale-factor=1", "--disable-dev-shm-usage"]:
        o.add_argument(arg)
    d = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)
    seen = {"collecting": None, "trained": None}
    try:
        d.get(a.url)
        print("ready", flush=True)
        t0 = time.time()
        last_frame, last_change = None, time.time()
        while time.time() - t0 < a.limit:
            s = d.execute_script("return window.lastSnapshot;")
            if s is not None and (s.get("epoch"), s["frame"]) != last_frame:
                last_frame, last_change = (s.get("epoch"), s["frame"]), time.time()
            elif s is not None and time.time() - last_change > a.quiet:
                break
            drawn = d.execute_script("return window.drawnSnapshot;")
            if drawn and seen["collecting"] is None and drawn.get("collecting_box") \
                    and any(p["teacher"] for p in drawn["people"]):
                shot = shoot(d, shots / "collecting.png")
                if shot["snapshot"].get("collecting_box"):
                    seen["collecting"] = shot
            if drawn and seen["trained"] is None and drawn["trained"] and drawn["detections"]:
                seen["trained"] = shoot(d, shots / "trained.png")
            time.sleep(0.05)
        panel = {k: d.find_element("id", k).text for k in
                 ["state", "collected", "trained", "heard", "said", "transitions", "fps",
                  "timings", "teacher", "eye", "hand"]}
        out = {"states": d.execute_script("return window.seenStates;"),
               "titles": d.execute_script("return window.seenTitles;"),
               "charts": d.execute_script("return window.chartsDrawn;"),
               "chart_px": chart_pixels(d, shots / "end.png"),
               "last": d.execute_script("return window.lastSnapshot;"),
               "panel": panel, "shots": seen}
        Path(a.out).write_text(json.dumps(out))
    finally:
        d.quit()


def chart_pixels(d, path):
    """Screenshot now (the page as it ends); per strip chart, how many of its pixels are
    coloured (its lines and bars: the background, grid and text are white or grey)."""
    d.save_screenshot(str(path))
    img = Image.open(path).convert("RGB")
    out = {}
    for cid in ["chart-eye", "chart-score", "chart-collected"]:
        r = d.execute_script(
            f"const r = document.getElementById('{cid}').getBoundingClientRect();"
            "return [r.left, r.top, r.width, r.height];")
        box = img.crop((round(r[0]) + 2, round(r[1]) + 2, round(r[0] + r[2]) - 2, round(r[1] + r[3]) - 2))
        b = box.tobytes()
        out[cid] = sum(1 for i in range(0, len(b), 3) if max(b[i:i + 3]) - min(b[i:i + 3]) > 40)
    return out


def shoot(d, path):
    """Screenshot now; the pixels on the top edge of the collected box and the teacher box
    (the page's own drawing, 4 px lines) and of the best detection's box (3 px), in page
    coordinates."""
    # What the overlay was drawn from, the same before and after the screenshot.
    for _ in range(20):
        before = d.execute_script("return window.drawnSnapshot;")
        d.save_screenshot(str(path))
        after = d.execute_script("return window.drawnSnapshot;")
        if before and after and (before.get("epoch"), before["frame"]) == (after.get("epoch"), after["frame"]):
            break
        time.sleep(0.02)
    s = after
    rect = d.execute_script(
        "const r = document.getElementById('overlay').getBoundingClientRect();"
        "return [r.left, r.top, r.width, r.height];")
    img = Image.open(path).convert("RGB")
    sx, sy = rect[2] / s["width"], rect[3] / s["height"]

    def edge(b, inset=2):
        if not b:
            return None
        x = rect[0] + (b[0] + b[2]) / 2 * sx
        y = rect[1] + (b[1] + inset) * sy
        return list(img.getpixel((round(x), round(y))))

    best = max(s.get("detections") or [], key=lambda d: d["score"], default=None)

    teacher = next((p["box"] for p in s["people"] if p["teacher"]), None)
    return {"snapshot": s, "collected_px": edge(s.get("collecting_box")),
            "teacher_px": edge(teacher),
            "detection": best, "detection_px": edge(best["bbox"], 1.5) if best else None,
            "rect": rect, "file": str(path)}


if __name__ == "__main__":
    main()
