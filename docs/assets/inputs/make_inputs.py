"""Writes the montage's textured OBJ: a tilted square (two triangles) with a 64x64 PNG of four
coloured quadrants, a white ring and a dark cross, so orientation and filtering show.
Run: pip install pillow && python3 make_inputs.py
"""
import math

from PIL import Image, ImageDraw

size = 64
image = Image.new("RGB", (size, size))
draw = ImageDraw.Draw(image)
quadrants = [(220, 40, 40), (40, 170, 60), (40, 80, 220), (230, 200, 40)]
for q, colour in enumerate(quadrants):
    x, y = (q % 2) * size // 2, (q // 2) * size // 2
    draw.rectangle([x, y, x + size // 2 - 1, y + size // 2 - 1], fill=colour)
draw.ellipse([12, 12, 51, 51], outline=(245, 245, 245), width=5)
draw.line([0, 0, size, size], fill=(20, 20, 20), width=3)
image.save("quadrants.png")

with open("quadrants.mtl", "w") as f:
    f.write("newmtl quadrants\nKd 1 1 1\nmap_Kd quadrants.png\n")

tilt = math.radians(30)
corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
with open("quadrants.obj", "w") as f:
    f.write("mtllib quadrants.mtl\n")
    for x, y in corners:
        f.write(f"v {x} {y * math.cos(tilt):.6f} {y * math.sin(tilt):.6f}\n")
    for x, y in corners:
        f.write(f"vt {(x + 1) / 2} {(y + 1) / 2}\n")
    f.write("usemtl quadrants\nf 1/1 2/2 3/3 4/4\n")
