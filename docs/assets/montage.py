"""Joins labelled PNGs two to a row: montage.py OUT.png LABEL IMAGE [LABEL IMAGE ...]."""
import sys

from PIL import Image, ImageDraw

out, pairs = sys.argv[1], sys.argv[2:]
tiles = [(pairs[i], Image.open(pairs[i + 1]).convert("RGB")) for i in range(0, len(pairs), 2)]
w, h = tiles[0][1].size
label_h, columns = 18, 2
rows = (len(tiles) + columns - 1) // columns
sheet = Image.new("RGB", (columns * w, rows * (h + label_h)), (255, 255, 255))
draw = ImageDraw.Draw(sheet)
for k, (label, image) in enumerate(tiles):
    x, y = (k % columns) * w, (k // columns) * (h + label_h)
    draw.text((x + 4, y + 3), label, fill=(0, 0, 0))
    sheet.paste(image, (x, y + label_h))
sheet.save(out)
