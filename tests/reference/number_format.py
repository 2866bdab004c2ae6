#!/usr/bin/env python3
"""Reference strings for strapcal's number formatter (run once, output committed).

Writes number_format.tsv next to this script: one line per (style, decimals,
value) with the string the style's documented rule gives, computed here with
Python's own `format` (correctly rounded from the exact binary value, as
Rust's `{:.N}` and `{:.Ne}`), independently of the Rust code:

  fixed      N decimals                                   format(v, '.Nf')
  signed     '+.4e' when v != 0 and |v| outside [1e-3, 1e6), else '+.4f'
  unsigned   signed without a leading '+'
  sigma      unsigned of |v|
  compact    '.3e' when v != 0 and |v| outside [1e-3, 1e5), else
             (3 - floor(log10|v|)) decimals (at least 0; 0 for v = 0)
  short      '.3e' when v != 0 and |v| outside [1e-3, 1e4), else '.4f'
  scientific '.3e' always
  fixed_signed    N decimals with a sign                  format(v, '+.Nf')
  exponent        N mantissa decimals                     format(v, '.Ne')
  exponent_signed N mantissa decimals with a sign         format(v, '+.Ne')

Python writes exponents as e-05 / e+06, Rust as e-5 / e6: the exponent is
rewritten to Rust's form. Non-finite and absent values give '—'. Values are
written with repr (shortest round trip), so the test reads back the same f64.

Usage: python3 tests/reference/number_format.py   (standard library only)
"""
import math
import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))
MISSING = "—"


def rust_exp(s):
    m = re.fullmatch(r"([+-]?[0-9.]+)e([+-])0*([0-9]+)", s)
    mant, sign, digits = m.groups()
    return f"{mant}e{'-' if sign == '-' else ''}{digits}"


def fixed(v, d):
    return format(v, f".{d}f") if math.isfinite(v) else MISSING


def signed(v):
    if not math.isfinite(v):
        return MISSING
    a = abs(v)
    if a != 0.0 and not (1e-3 <= a < 1e6):
        return rust_exp(format(v, "+.4e"))
    return format(v, "+.4f")


def unsigned(v):
    s = signed(v)
    return s[1:] if s.startswith("+") else s


def sigma(v):
    return unsigned(abs(v)) if math.isfinite(v) else MISSING


def compact(v):
    if not math.isfinite(v):
        return MISSING
    a = abs(v)
    if a != 0.0 and not (1e-3 <= a < 1e5):
        return rust_exp(format(v, ".3e"))
    digits = 0 if a == 0.0 else max(3 - math.floor(math.log10(a)), 0)
    return format(v, f".{digits}f")


def short(v):
    if not math.isfinite(v):
        return MISSING
    if v != 0.0 and not (1e-3 <= abs(v) < 1e4):
        return rust_exp(format(v, ".3e"))
    return format(v, ".4f")


def scientific(v):
    return rust_exp(format(v, ".3e")) if math.isfinite(v) else MISSING


def fixed_signed(v, d):
    return format(v, f"+.{d}f") if math.isfinite(v) else MISSING


def exponent(v, d):
    return rust_exp(format(v, f".{d}e")) if math.isfinite(v) else MISSING


def exponent_signed(v, d):
    return rust_exp(format(v, f"+.{d}e")) if math.isfinite(v) else MISSING


# At and around every threshold of the rules (1e-3, 1e4, 1e5, 1e6), both
# signs, zero, and the non-finite ones; no exact decimal ties.
BASE = [0.0, 1e-3, 9.999e-4, 0.1234567, 1.0, 12.3456789, 9999.4, 1e4,
        99999.4, 1e5, 999_999.9, 1e6, 3.2e7, 1e-12, 2.5e-5, 0.5, 123_456.789,
        0.012346, 1.0004]
VALUES = []
for x in BASE:
    VALUES += [x, -x]
VALUES += [math.nan, math.inf, -math.inf]


def text(v):
    if math.isnan(v):
        return "NaN"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


rows = []
for v in VALUES:
    for d in (0, 1, 2, 3, 6):
        rows.append(("fixed", d, text(v), fixed(v, d)))
        rows.append(("fixed_signed", d, text(v), fixed_signed(v, d)))
        rows.append(("exponent", d, text(v), exponent(v, d)))
        rows.append(("exponent_signed", d, text(v), exponent_signed(v, d)))
    for name, f in (("signed", signed), ("unsigned", unsigned), ("sigma", sigma),
                    ("compact", compact), ("short", short), ("scientific", scientific)):
        rows.append((name, 0, text(v), f(v)))
for name in ("fixed", "signed", "unsigned"):
    rows.append((name + "_opt", 3, "none", MISSING))

with open(os.path.join(HERE, "number_format.tsv"), "w", encoding="utf-8") as out:
    out.write("# style\tdecimals\tvalue\texpected  (tests/reference/number_format.py)\n")
    for r in rows:
        out.write("\t".join(str(c) for c in r) + "\n")
