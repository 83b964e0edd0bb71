"""Prints the advance widths of DejaVu Sans that crates/ttmr-cli/src/svg.rs lays text out with
(`ADVANCE` for U+0020–U+007E and `WIDE` for the other characters the figures use), in units of
1/2048 em, from crates/ttmr-cli/fonts/DejaVuSans-ttmr.ttf. Needs fonttools.
    python3 tools/fonts/widths.py
"""
from pathlib import Path

from fontTools.ttLib import TTFont

font = TTFont(Path(__file__).resolve().parents[2] / "crates/ttmr-cli/fonts/DejaVuSans-ttmr.ttf")
assert font["head"].unitsPerEm == 2048
cmap, metrics = font.getBestCmap(), font["hmtx"]


def advance(char: str) -> int:
    return metrics[cmap[ord(char)]][0]


ascii_widths = [advance(chr(c)) for c in range(0x20, 0x7F)]
print("const ADVANCE: [u16; 95] = [")
for start in range(0, 95, 12):
    print("    " + ", ".join(str(w) for w in ascii_widths[start:start + 12]) + ",")
print("];")
others = "·×Δθτψωσ±°−■●✕⁰¹²³⁴⁵⁶⁷⁸⁹⁻"
print("const WIDE: [(char, u16); %d] = [" % len(others))
for char in others:
    print(f"    ('{char}', {advance(char)}),")
print("];")
print("// U+0304 (combining macron) has advance", advance("\u0304"))
