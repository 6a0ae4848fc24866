#!/usr/bin/env python3
"""Which part of PushT's success test the episodes of an `eval --env pusht --json` run miss.

The test (crate/src/env/pusht.rs, as gym-pusht's): the norm of the pusher's and the block's
position errors together under 20 px, and the block's angle within pi/9. For each model, per
episode: the pusher within 20 px of its goal position, the block within 20 px of its, the angle
within pi/9, the position test (both together), and success; and the pairs whose goal angle is
already within pi/9 of the start's (no turn needed).

Usage: straightedge eval --env pusht ... --json | python3 scripts/research/pusht-failures.py
"""
import json
import math
import sys

POS, ANGLE = 20.0, math.pi / 9


def wrap(a):
    return abs((a + math.pi) % (2 * math.pi) - math.pi)


run = json.load(sys.stdin)
if run["env"] != "pusht":
    sys.exit(f"this is a {run['env']} run, not pusht")
for result in run["results"]:
    counts = dict(episodes=0, pusher=0, block=0, angle=0, position=0, success=0, no_turn=0)
    for seed_index, seed in enumerate(result["per_seed"]):
        for k, final in enumerate(seed["final_states"]):
            pair = run["pairs"][seed_index][k]
            start, goal = pair["start"], pair["goal"]
            pusher = math.dist(final[0:2], goal[0:2])
            block = math.dist(final[2:4], goal[2:4])
            counts["episodes"] += 1
            counts["pusher"] += pusher < POS
            counts["block"] += block < POS
            counts["angle"] += wrap(final[4] - goal[4]) < ANGLE
            counts["position"] += math.hypot(pusher, block) < POS
            counts["success"] += seed["success"][k]
            counts["no_turn"] += wrap(start[4] - goal[4]) < ANGLE
    print(json.dumps({"model": result["model"], "mode": run["mode"], **counts}))
