"""Which lit lamps a collection's camera shows while the expert waits at a
light and when it drives off on green.

A learned driver decides from one RGB frame; if its own light's lamp is
out of view at the stop point, it can tell that the light turned green
only from other lamps or from cross traffic. This counts, per situation,
the frames with a red, yellow or green lamp in view (pixels of the
traffic-light class in the lamp's colour, the thresholds of
``sim/tests/render.rs``) and those with none.

    python examples/lamps_in_view.py data/val data/val-s13

Situations, as ``agent probe`` sorts them: *waiting at a light* is the car
standing (under 0.5 m/s) with the light intention at 0; *light turned
green* is the car still standing, the light intention back at 1, in the
same standstill in which it waited at a light.
"""

import argparse
import collections

import numpy as np

import samdrive

TRAFFIC_LIGHT = 5
STANDING = 0.5


def lamps(frame):
    """The lit colours in view: a subset of {"red", "yellow", "green"}."""
    px = frame["rgb"][frame["segmentation"] == TRAFFIC_LIGHT].astype(np.int16)
    if len(px) == 0:
        return set()
    r, g, b = px[:, 0], px[:, 1], px[:, 2]
    seen = set()
    if np.any((r > 180) & (g < 90)):
        seen.add("red")
    if np.any((r > 180) & (g > 140) & (b < 90)):
        seen.add("yellow")
    if np.any((g > 150) & (r < 120)):
        seen.add("green")
    return seen


def situations(ds):
    """(situation, frame) for the frames of the two situations, episode by
    episode (a standstill never spans two episodes)."""
    for _, start, n in ds.spans():
        waited = False
        for i in range(start, start + n):
            f = ds[i]
            if f["speed"] >= STANDING:
                waited = False
            elif f["intentions"][0] == 0.0:
                waited = True
                yield "waiting at a light", f
            elif waited:
                yield "light turned green", f


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="+", help="collection directories")
    ap.add_argument("--every", type=int, default=5,
                    help="look at every Nth waiting frame (all light-turned-green frames)")
    args = ap.parse_args()
    for d in args.data:
        ds = samdrive.Dataset(d)
        counts = collections.defaultdict(collections.Counter)
        seen = collections.Counter()
        for situation, f in situations(ds):
            seen[situation] += 1
            if situation == "waiting at a light" and seen[situation] % args.every:
                continue
            lit = lamps(f)
            counts[situation]["frames"] += 1
            counts[situation]["none"] += not lit
            for c in lit:
                counts[situation][c] += 1
        print(f"{d}: {len(ds)} frames")
        for situation in ("waiting at a light", "light turned green"):
            c = counts[situation]
            n = max(c["frames"], 1)
            print(f"  {situation:<20} {seen[situation]:>6} frames ({c['frames']} looked at): "
                  + ", ".join(f"{k} lamp {100 * c[k] / n:.0f} %" for k in ("red", "yellow", "green"))
                  + f", none {100 * c['none'] / n:.0f} %")


if __name__ == "__main__":
    main()
