"""Where a turn in place fits: the axle positions from which the chair can turn through a heading range.

For each axle-midpoint position (x, y) on a grid around ``--at``, the chair is placed at rest at
every heading of the turn (``--from`` to ``--to`` degrees, in ``--step`` degree steps) and the
position counts as feasible when at none of them the chassis touches an obstacle or a range reading
falls below the task's ``crash_range`` (0.05 m, ``conf/task/autonomous.yaml``): the two crash rules
of ``wcrl.tasks.navigation``. Static placement, so it is the geometry's bound, not a driving test
(the chair also moves while it turns). Prints the grid (``#`` feasible) and the feasible box.

``--margin M`` asks for M metres to spare under both rules (contact within M, a range below
crash_range + M): the track's turns in place are sized to fit with 0.10 m (docs/decisions.md, "A lift
the chair can turn in"; tests/test_worlds.py pins it). Sc.2's lift (Table 3.2 task 10) with this
chair (1.10 x 0.64 m, axle 0.30 m from the rear):

    python -m wcrl.sim.turn_window --world wst_train --at 14.9,2.95 --from -10 --to 184 --margin 0.1
    python -m wcrl.sim.turn_window --world wst_train_tight --at 14.8,2.75 --from -10 --to 184
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from wcrl.config import compose
from wcrl.sim.simulator import WheelchairSim
from wcrl.sim.world import Pose2D, load_world


def turn_window(sim: WheelchairSim, xs, ys, headings_deg, crash_range: float, margin: float = 0.0) -> np.ndarray:
    """Boolean grid [len(xs), len(ys)]: the turn through every heading fits at (x, y), with ``margin``
    metres to spare under both crash rules."""
    ok = np.zeros((len(xs), len(ys)), dtype=bool)
    heads = [math.radians(h) for h in headings_deg]
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            ok[i, j] = all(sim.pose_is_free(Pose2D(float(x), float(y), h), margin=margin)
                           and float(sim.reset(Pose2D(float(x), float(y), h))["clearance"][0]) >= crash_range + margin
                           for h in heads)
    return ok


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", default="wst_train", help="a shipped world's name or a world file")
    ap.add_argument("--at", required=True, metavar="X,Y", help="grid centre (m)")
    ap.add_argument("--half", type=float, default=0.3, help="grid half-width (m)")
    ap.add_argument("--res", type=float, default=0.02, help="grid spacing (m)")
    ap.add_argument("--from", dest="h0", type=float, required=True, help="first heading of the turn (deg)")
    ap.add_argument("--to", dest="h1", type=float, required=True, help="last heading of the turn (deg)")
    ap.add_argument("--step", type=float, default=4.0, help="heading step (deg)")
    ap.add_argument("--crash-range", type=float, default=None,
                    help="range-reading crash threshold (m); default: the task config's crash_range")
    ap.add_argument("--margin", type=float, default=0.0, help="metres to spare under both crash rules")
    args = ap.parse_args(argv)
    try:
        cx, cy = (float(v) for v in args.at.split(","))
    except ValueError:
        ap.error(f"--at takes X,Y, got {args.at!r}")
    if args.res <= 0 or args.half <= 0 or args.step <= 0:
        ap.error("--half, --res and --step must be > 0")
    crash_range = (float(compose("train").task.crash_range) if args.crash_range is None
                   else float(args.crash_range))
    if crash_range < 0:
        ap.error("--crash-range must be >= 0")
    n = int(round(args.half / args.res))
    xs = cx + args.res * np.arange(-n, n + 1)
    ys = cy + args.res * np.arange(-n, n + 1)
    sign = 1.0 if args.h1 >= args.h0 else -1.0
    heads = list(np.arange(args.h0, args.h1, sign * args.step)) + [args.h1]
    sim = WheelchairSim(load_world(args.world))
    try:
        ok = turn_window(sim, xs, ys, heads, crash_range, max(0.0, args.margin))
    finally:
        sim.close()
    print(f"{args.world}: turn from {args.h0:g} to {args.h1:g} deg, crash range {crash_range:g} m, margin {args.margin:g} m; "
          f"rows x, columns y from {ys[0]:.2f} by {args.res:g} m ('#': fits)")
    for i, x in enumerate(xs):
        print(f"x {x:6.2f}  " + "".join("#" if v else "." for v in ok[i]))
    out = {"feasible": int(ok.sum()), "cells": int(ok.size)}
    if ok.any():
        ii, jj = np.nonzero(ok)
        out |= {"x": (float(xs[ii.min()]), float(xs[ii.max()])), "y": (float(ys[jj.min()]), float(ys[jj.max()]))}
        print(f"fits at {out['feasible']} of {out['cells']} positions: x {out['x'][0]:.2f}..{out['x'][1]:.2f}, "
              f"y {out['y'][0]:.2f}..{out['y'][1]:.2f}")
    else:
        print("fits nowhere on this grid")
    return out


if __name__ == "__main__":
    main()
