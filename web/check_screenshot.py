"""Checks a screenshot of the page: not blank, and the reference path, the vehicle's
track and the best rollouts each drawn (pixels of their colours in the canvas).

    python3 check_screenshot.py SHOT.png [--before-flight]
With --before-flight, a page that has not flown yet: only the reference path is wanted.
Prints what it counted; exits non-zero, naming what is missing, when the picture fails.
"""
import struct
import sys
import zlib


def read_png(path):
    """The PNG at `path` as (width, height, channels, rows of bytes); 8-bit RGB or RGBA."""
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        sys.exit(f"{path}: not a PNG")
    pos, idat, header = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    width, height, depth, colour, _, _, interlace = header
    if depth != 8 or colour not in (2, 6) or interlace:
        sys.exit(f"{path}: expected 8-bit RGB(A), non-interlaced; got depth {depth}, colour {colour}")
    channels = 3 if colour == 2 else 4
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, prev = [], bytearray(stride)
    for y in range(height):
        kind = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b = prev[i]
            c = prev[i - channels] if i >= channels else 0
            if kind == 1:
                line[i] = (line[i] + a) & 255
            elif kind == 2:
                line[i] = (line[i] + b) & 255
            elif kind == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(line)
        prev = line
    return width, height, channels, rows


def main():
    path = sys.argv[1]
    before_flight = "--before-flight" in sys.argv[2:]
    width, height, channels, rows = read_png(path)
    # The colours main.js draws with (the rollouts at full and partial opacity over white).
    wanted = {
        "reference path": lambda r, g, b: abs(r - 197) < 12 and abs(g - 204) < 12 and abs(b - 214) < 12,
        "vehicle track": lambda r, g, b: r < 80 and 90 < g < 140 and b > 200,
        "best rollouts": lambda r, g, b: r > 220 and 80 < g < 200 and b < 160 and r - b > 80,
    }
    counts = dict.fromkeys(wanted, 0)
    total, total_sq, n = 0.0, 0.0, 0
    for line in rows:
        for x in range(0, width * channels, channels):
            r, g, b = line[x], line[x + 1], line[x + 2]
            y = 0.299 * r + 0.587 * g + 0.114 * b
            total += y
            total_sq += y * y
            n += 1
            for name, test in wanted.items():
                if test(r, g, b):
                    counts[name] += 1
    variance = total_sq / n - (total / n) ** 2
    print(f"{path}: {width}×{height}, luminance variance {variance:.0f}, pixels {counts}")
    if variance < 100:
        sys.exit(f"{path} looks blank: luminance variance {variance:.0f}")
    if before_flight:
        # Before a flight only the path is drawn, and the page's text edges and borders have
        # its grey too (some 2,000 pixels of an empty canvas): count only the pixels inside
        # a stroke, grey with their four neighbours, which the 6 px path has and they lack.
        grey = wanted["reference path"]
        at = lambda x, y: grey(*rows[y][x * channels : x * channels + 3])
        inside = sum(
            1
            for y in range(1, height - 1)
            for x in range(1, width - 1)
            if at(x, y) and at(x - 1, y) and at(x + 1, y) and at(x, y - 1) and at(x, y + 1)
        )
        print(f"{path}: {inside} pixels inside the path's strokes")
        if inside < 1000:
            sys.exit(f"{path}: no path drawn before the flight ({inside} pixels inside its strokes, under 1000)")
        return
    missing = [name for name, c in counts.items() if c < 200]
    if missing:
        sys.exit(f"{path}: too few pixels of the {', '.join(missing)} (under 200 each)")


main()
