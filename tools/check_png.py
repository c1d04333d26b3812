#!/usr/bin/env python3
"""Checks PNG files with Python's own zlib (a decoder independent of sawcal's).

For each file: signature, every chunk's CRC-32, IHDR = 8-bit RGB, the IDAT zlib
stream inflated and its scanline filters undone (None, Sub, Up), and the image
not blank (at least two colours). Exit 0 when every file passes, 1 otherwise.
"""
import struct
import sys
import zlib


def check(path):
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return "bad signature"
    at, idat, width, height = 8, b"", 0, 0
    while at < len(data):
        (length,) = struct.unpack(">I", data[at:at + 4])
        kind = data[at + 4:at + 8]
        body = data[at + 8:at + 8 + length]
        (crc,) = struct.unpack(">I", data[at + 8 + length:at + 12 + length])
        if zlib.crc32(kind + body) & 0xFFFFFFFF != crc:
            return "CRC mismatch in " + kind.decode("ascii", "replace")
        if kind == b"IHDR":
            width, height, depth, colour = struct.unpack(">IIBB", body[:10])
            if (depth, colour) != (8, 2):
                return "not 8-bit RGB"
        elif kind == b"IDAT":
            idat += body
        at += 12 + length
        if kind == b"IEND":
            break
    if at != len(data):
        return "bytes after IEND"
    raw = zlib.decompress(idat)
    stride = width * 3
    if len(raw) != (stride + 1) * height:
        return "decoded size %d, expected %d" % (len(raw), (stride + 1) * height)
    prev = bytearray(stride)
    colours = set()
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            if f == 1:
                line[i] = (line[i] + (line[i - 3] if i >= 3 else 0)) & 0xFF
            elif f == 2:
                line[i] = (line[i] + prev[i]) & 0xFF
            elif f != 0:
                return "unexpected filter %d" % f
        if y % 16 == 0:
            colours.update(bytes(line[i:i + 3]) for i in range(0, stride, 3))
        prev = line
    if len(colours) < 2:
        return "blank image"
    return None


def main(paths):
    failed = 0
    for path in paths:
        problem = check(path)
        print("%s: %s" % (path, problem or "ok"))
        failed += problem is not None
    return 1 if failed or not paths else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
