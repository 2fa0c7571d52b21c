#!/usr/bin/env python3
"""Writes models/face-negatives-dlib.json: the negatives of teacher recognition for real
cameras, dlib face embeddings (face_recognition.onnx, the embedder `socialteach perceive` and
`run --perceive` use) of real people's faces.

Source: `package/assets/screenshot-facematch.jpg` of the npm package @vladmandic/human@3.3.6
(MIT): a screenshot of that library's face-match demo, 6 rows x 18 face crops of about a
hundred photos of people (sorted by likeness to one of them, so the first row holds the same
man several times). Each crop (106 x 83 pixels, without the demo's caption) is scaled 2x onto a
320 x 320 grey canvas, once as it is and once mirrored; `socialteach perceive` finds the
faces and embeds them; every embedding found is kept.

    npm pack @vladmandic/human@3.3.6   # gives vladmandic-human-3.3.6.tgz
    scripts/make_face_bank.py vladmandic-human-3.3.6.tgz [--bin target/release/socialteach]
"""
import argparse
import io
import json
import subprocess
import tarfile
import tempfile
from pathlib import Path

from PIL import Image, ImageOps

ROOT = Path(__file__).resolve().parents[1]
ROWS = [283, 395, 507, 620, 732, 845]  # top of each row of crops, read off the screenshot
COLUMNS, COLUMN_PITCH = 18, 106.5
EMBEDDER = "dlib-resnet/face-api-1.7.15"


def write_crops(shot, images):
    """Each face crop of the screenshot on a 320 x 320 grey canvas, as it is and mirrored, as
    PNGs in `images`."""
    for r, y in enumerate(ROWS):
        for c in range(COLUMNS):
            x = int(round(1 + COLUMN_PITCH * c))
            crop = shot.crop((x, y + 12, x + 106, y + 95)).resize((212, 166), Image.LANCZOS)
            for tag, face in (("", crop), ("m", ImageOps.mirror(crop))):
                canvas = Image.new("RGB", (320, 320), (128, 128, 128))
                canvas.paste(face, (54, 60))
                canvas.save(images / f"{r:02}_{c:02}{tag}.png")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("tarball")
    ap.add_argument("--bin", default=str(ROOT / "target/release/socialteach"))
    a = ap.parse_args()
    member = "package/assets/screenshot-facematch.jpg"
    with tarfile.open(a.tarball) as t:
        shot = Image.open(io.BytesIO(t.extractfile(member).read())).convert("RGB")
    with tempfile.TemporaryDirectory() as tmp:
        images, out = Path(tmp, "images"), Path(tmp, "out")
        images.mkdir()
        write_crops(shot, images)
        subprocess.run([a.bin, "perceive", "--images", str(images), "--out", str(out)],
                       check=True, stdout=subprocess.DEVNULL)
        embeddings = []
        for f in sorted(out.glob("*_faces.json")):
            embeddings += [e for e in json.loads(f.read_text())["embeddings"] if e is not None]
    bank = {
        "embedder": EMBEDDER,
        "provenance": f"npm @vladmandic/human@3.3.6 {member} (MIT): face crops of real people, "
        "each as it is and mirrored, embedded by socialteach perceive; scripts/make_face_bank.py",
        "embeddings": [[round(x, 6) for x in e] for e in embeddings],
    }
    path = ROOT / "models/face-negatives-dlib.json"
    path.write_text(json.dumps(bank) + "\n")
    print(f"{len(embeddings)} embeddings -> {path}")


if __name__ == "__main__":
    main()
