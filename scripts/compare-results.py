#!/usr/bin/env python3
"""Compares two trees of vpush results (JSON and Markdown) apart from what may differ between runs.

    python3 scripts/compare-results.py results out/reproduce

Ignored: timings (keys ending in _ms or _us, their _median and _p95, wall_s, and any `timings` record), git revisions,
and in Markdown the lines that carry them. The recorded configurations (`config`, `pipeline`) are compared
separately: their
differences are listed (a redesign may rename or derive a setting) but do not fail the comparison. Charts
(PNG) are not compared. Exits 1 if any result differs.
"""
import json
import re
import sys
from pathlib import Path

TIMING = re.compile(r"(_ms|_us|_ms_median|_us_median|_ms_p95|^wall_s|_wall_s)$")
# Recorded configurations (`config`, and push-eval's copy of its pipeline) are compared apart.
CONFIGS = ("config", "pipeline")
SKIP = {"timings", "git_rev", *CONFIGS}


def strip(value):
    if isinstance(value, dict):
        return {k: strip(v) for k, v in value.items() if k not in SKIP and not TIMING.search(k)}
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def leaves(value, prefix=""):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from leaves(v, f"{prefix}.{k}" if prefix else k)
    else:
        yield prefix, value


def first_difference(a, b, path=""):
    if type(a) is not type(b):
        return path, a, b
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path}.{k}", a.get(k, "<missing>"), b.get(k, "<missing>")
            d = first_difference(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{path}[len]", len(a), len(b)
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if a == b else (path, a, b)


TIMING_LINE = re.compile(r"(ms\b|Wall time|git [0-9a-f]{12})")


def markdown_rows(text):
    """The Markdown without timing cells: timing columns are dropped by header."""
    out = []
    drop = []
    for line in text.splitlines():
        if line.startswith("#") or line.startswith("Wall time") or "planning per step" in line:
            continue
        cells = line.split("|")
        if line.startswith("|") and any("[ms]" in c for c in cells):
            drop = [i for i, c in enumerate(cells) if "[ms]" in c]
            out.append("|".join(c for i, c in enumerate(cells) if i not in drop))
            continue
        if line.startswith("|") and drop and len(cells) > max(drop):
            if set(line) <= set("|-"):
                out.append(line)
                continue
            out.append("|".join(c for i, c in enumerate(cells) if i not in drop))
            continue
        if not line.startswith("|"):
            drop = []
        out.append(line)
    return out


def main(a_root, b_root):
    a_root, b_root = Path(a_root), Path(b_root)
    failed = 0
    for a in sorted(a_root.rglob("*")):
        if a.suffix not in (".json", ".md") or not a.is_file():
            continue
        b = b_root / a.relative_to(a_root)
        name = a.relative_to(a_root)
        if not b.exists():
            print(f"missing   {name}")
            continue
        if a.suffix == ".json":
            ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
            d = first_difference(strip(ja), strip(jb))
            if isinstance(ja, dict) and any(k in ja for k in CONFIGS):
                ca = dict(leaves({k: ja.get(k) for k in CONFIGS if k in ja}))
                cb = dict(leaves({k: jb.get(k) for k in CONFIGS if k in jb}))
                changed = sorted(k for k in set(ca) | set(cb) if ca.get(k, "<absent>") != cb.get(k, "<absent>"))
                if changed:
                    print(f"config    {name}: " + ", ".join(
                        f"{k}: {ca.get(k, '<absent>')} -> {cb.get(k, '<absent>')}" for k in changed))
        else:
            ra, rb = markdown_rows(a.read_text()), markdown_rows(b.read_text())
            d = None
            for i, (x, y) in enumerate(zip(ra, rb)):
                if x != y:
                    d = (f"line {i}", x, y)
                    break
            if d is None and len(ra) != len(rb):
                d = ("lines", len(ra), len(rb))
        if d:
            failed += 1
            print(f"DIFFERS   {name} at {d[0]}: {str(d[1])[:200]} != {str(d[2])[:200]}")
        else:
            print(f"identical {name}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main(*sys.argv[1:3])
