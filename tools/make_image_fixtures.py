#!/usr/bin/env python3
"""Writes the small PNG fixtures of tests/io (stb writes only 8-bit PNGs, so the 16-bit ones come from here).

    python3 tools/make_image_fixtures.py          # writes tests/data/io/*.png

depth16.png: 16-bit gray, 4 x 3, pixel (x, y) = 1000 * y + 250 * x + 7 (millimetres; 65535 at (3, 2) to test the top).
rgb16.png:   16-bit RGB, 2 x 2 (a depth image must have one channel: the loader refuses it).
bomb.png:    8-bit gray, 1 x 1, whose IDAT inflates to 1 MB of zeros (a decompression bomb in miniature).
Standard library only (zlib, struct): no dependency for a fixture.
"""
import os
import struct
import zlib


def chunk(kind, data):
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def png_of(width, height, depth, color_type, raw):
    ihdr = struct.pack(">IIBBBBB", width, height, depth, color_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")


def png16(width, height, channels, value):
    color_type = {1: 0, 3: 2}[channels]
    raw = b""
    for y in range(height):
        raw += b"\x00"  # filter: none
        for x in range(width):
            for c in range(channels):
                raw += struct.pack(">H", value(x, y, c))
    return png_of(width, height, 16, color_type, raw)


def main():
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "io")
    os.makedirs(out, exist_ok=True)
    depth = png16(4, 3, 1, lambda x, y, c: 65535 if (x, y) == (3, 2) else 1000 * y + 250 * x + 7)
    rgb = png16(2, 2, 3, lambda x, y, c: 20000 * c + 100 * x + y)
    bomb = png_of(1, 1, 8, 0, bytes(1 << 20))
    for name, data in (("depth16.png", depth), ("rgb16.png", rgb), ("bomb.png", bomb)):
        with open(os.path.join(out, name), "wb") as f:
            f.write(data)
        print(f"wrote tests/data/io/{name} ({len(data)} bytes)")


if __name__ == "__main__":
    main()
