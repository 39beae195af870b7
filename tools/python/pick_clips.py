"""The clips the README's figures are measured on, from a folder `mocap prepare` wrote: clips
of its validation split (never trained on) and of the actions it held out whole.

    python3 tools/python/pick_clips.py target/data/bandai-hour validation > val30.txt
    python3 tools/python/pick_clips.py target/data/bandai-hour held-out --count 24 > runs24.txt
    mocap eval $(cat val30.txt) --map bandai --arms 0.8 --legs 1.3 --model hour.safetensors

`validation`: of each action's validation clips in name order (Bandai names the action:
`dataset-2_<action>_<style>_<n>.bvh`), `--per-action` evenly spaced (3), and `--per-walk` (4)
of each action whose name starts with `walk`; mirrored copies are left out. `held-out`:
`--count` clips evenly spaced in name order among those of the held-out actions.
"""
import argparse, json, os, re


def action(path):
    m = re.match(r"dataset-2_(.*?)_[a-z-]+_\d+\.bvh$", os.path.basename(path))
    return m.group(1) if m else os.path.basename(path)


def evenly(items, n):
    items = sorted(items)
    return [items[int(i * len(items) / n)] for i in range(min(n, len(items)))]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("dataset")
    p.add_argument("which", choices=["validation", "held-out"])
    p.add_argument("--per-action", type=int, default=3)
    p.add_argument("--per-walk", type=int, default=4)
    p.add_argument("--count", type=int, default=24)
    a = p.parse_args()
    with open(os.path.join(a.dataset, "manifest.json")) as f:
        windows = json.load(f)["windows"]
    real = [w for w in windows if "mirror" not in os.path.basename(w["clip"])]
    if a.which == "held-out":
        clips = sorted({w["clip"] for w in real if w["held_out"]})
        picked = evenly(clips, a.count)
    else:
        by_action = {}
        for w in real:
            if w["split"] == "validation" and not w["held_out"]:
                by_action.setdefault(action(w["clip"]), set()).add(w["clip"])
        picked = []
        for name in sorted(by_action):
            n = a.per_walk if name.startswith("walk") else a.per_action
            picked += evenly(by_action[name], n)
    print("\n".join(picked))


if __name__ == "__main__":
    main()
