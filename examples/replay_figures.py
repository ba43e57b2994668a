"""Figures of a `rulec replay` run: the vehicle-periods judged each way, by what the vehicle did.

    python examples/replay_figures.py OUT_DIR --near METRES [--level-ft FEET]

reads `OUT_DIR/verdicts.json` (the files, period and start of the run) and `OUT_DIR/log.jsonl`
(each period's verdicts), resamples the same files on the same grid with `rulec.tracks`, and
sorts every vehicle-period judged into classes that the monitors never see:

- `nobody near`: every other vehicle of the files is farther than --near metres from it at each
  of the period's samples (horizontally; vehicles not present count as far);
- `straight`: its heading at t_k + T is within 3 degrees of its heading at t_k, and, with
  --level-ft, its altitude within that many feet and above 2,000 ft (`straight level flight`);
- `turning`: the heading changes by 10 degrees or more over the period.

A vehicle's verdict in a period is the strongest of its observers' (misbehaving, else cooperative,
else uncertain), as the replay's summary counts it. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from rulec.tracks import grid_for, load, resample

VERDICTS = ("cooperative", "uncertain", "misbehaving")


def verdict_table(out: Path, names: tuple[str, ...], periods: int) -> np.ndarray:
    """log.jsonl -> (N, K) codes: -1 not judged, else an index into VERDICTS."""
    code = np.full((len(names), periods), -1)
    index = {n: i for i, n in enumerate(names)}
    rank = {"misbehaving": 3, "cooperative": 2, "uncertain": 1}
    best = np.zeros((len(names), periods), dtype=int)
    with (out / "log.jsonl").open() as f:
        for line in f:
            rec = json.loads(line)
            for target, verdict in zip(rec["target"], rec["verdict"], strict=True):
                i, k = index[target], rec["k"]
                if rank[verdict] > best[i, k]:
                    best[i, k] = rank[verdict]
                    code[i, k] = VERDICTS.index(verdict)
    return code


def nobody_near(path: np.ndarray, near: float, block: int = 8) -> np.ndarray:
    """Paths (N, K, S + 1, 2), NaN where absent -> (N, K): every other vehicle farther than
    ``near`` at every sample (blocks of periods, to bound the (N, N, block, S + 1) distances)."""
    n, k = path.shape[:2]
    out = np.empty((n, k), dtype=bool)
    for k0 in range(0, k, block):
        p = path[:, k0 : k0 + block]
        gap = np.hypot(*np.moveaxis(p[:, None] - p[None, :], -1, 0))
        gap[np.arange(n), np.arange(n)] = np.inf
        out[:, k0 : k0 + block] = np.all(np.nan_to_num(gap, nan=np.inf) > near, axis=(1, 3))
    return out


def classes(
    out: Path, near: float, level_ft: float | None
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The run's files resampled on its grid -> masks (N, K) per class, and the verdict codes."""
    run = json.loads((out / "verdicts.json").read_text())
    loaded = load(run["files"], max_gap=run["max_gap"])
    grid = grid_for(loaded.tracks, run["period"], run["substeps"], start=run["start"])
    grid = type(grid)(grid.start, grid.period, grid.substeps, run["periods"])
    smp = resample(loaded.tracks, grid, 0, grid.count)
    alone = nobody_near(smp.path, near)
    turn = np.full(smp.heading.shape, np.nan)
    turn[:, :-1] = np.degrees(np.angle(np.exp(1j * (smp.heading[:, 1:] - smp.heading[:, :-1]))))
    straight = np.abs(turn) < 3
    if level_ft is not None:
        climb = np.full(smp.alt.shape, np.nan)
        climb[:, :-1] = (smp.alt[:, 1:] - smp.alt[:, :-1]) / 0.3048
        straight &= (np.abs(climb) < level_ft) & (smp.alt / 0.3048 > 2000)
    masks = {
        "all": np.ones_like(alone),
        "nobody near": alone,
        "nobody near, straight": alone & straight,
        "nobody near, turning": alone & (np.abs(turn) >= 10),
        "someone near": ~alone,
    }
    return masks, verdict_table(out, loaded.tracks.names, run["periods"])


def table(masks: dict[str, np.ndarray], code: np.ndarray) -> str:
    rows = [
        "| vehicle-periods | judged | cooperative | uncertain | misbehaving |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for name, mask in masks.items():
        judged = mask & (code >= 0)
        n = int(judged.sum())
        counts = [int((judged & (code == v)).sum()) for v in range(3)]
        cells = [f"{c} ({100 * c / n:.1f} %)" if n else "0" for c in counts]
        rows.append(f"| {name} | {n} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="the --out folder of a rulec replay run")
    ap.add_argument("--near", type=float, required=True, help="metres: nobody within this is alone")
    ap.add_argument("--level-ft", type=float, help="feet per period: straight and level flight")
    args = ap.parse_args(argv)
    masks, code = classes(args.out, args.near, args.level_ft)
    print(table(masks, code))
    return 0


if __name__ == "__main__":
    sys.exit(main())
