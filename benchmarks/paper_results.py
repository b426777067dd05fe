"""The paper's results table (Pauly et al. 2005, Figs. 1, 10, 11, 12) beside phyxel's.

Runs each scene in ``scenes/paper/`` without rendering, into ``runs/<scene>/`` (render it
afterwards with ``phyxel render``), and prints initial/final nodes and surfels, crack fronts
created, merges and seconds per frame (median and mean over frames, frame 0 excluded), each
beside the paper's figure, with the speed-up and the issue's target of 20x the paper's speed.
Beside the wall seconds (the simulation steps only) it prints the process CPU seconds per
frame (writing the frame included) and the mean load average: on a shared machine wall
seconds grow with the load, CPU seconds much less.

    python benchmarks/paper_results.py [--preview] [--frames N] [--markdown] [scenes ...]

Results are also written to ``runs/paper_results[-preview].json``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from phyxel import Simulation, load_scene

ROOT = Path(__file__).resolve().parents[1]
TARGET_SPEEDUP = 20.0


@dataclass(frozen=True)
class Paper:
    """One line of the paper's figure captions."""

    figure: str
    nodes: tuple[float, float]
    surfels: tuple[float, float]
    seconds_per_frame: float


PAPER = {
    "fig01_sculpture": Paper("Fig. 1", (4.3e3, 6.5e3), (249e3, 310e3), 22.0),
    "fig10_bubble_gum": Paper("Fig. 10", (2.2e3, 3.3e3), (134e3, 144e3), 2.4),
    "fig11_twisted_bar": Paper("Fig. 11", (2e3, 3e3), (29e3, 45e3), 10.0),
    "fig12_controlled": Paper("Fig. 12", (4.6e3, 5.8e3), (49e3, 72e3), 6.0),
}


@dataclass
class Result:
    scene: str
    frames: int
    nodes: tuple[int, int]
    surfels: tuple[int, int]
    fronts_created: int
    merges: int
    fragments: int
    seconds_per_frame: float
    mean_seconds_per_frame: float
    status: str
    cpu_seconds_per_frame: float = float("nan")
    mean_cpu_seconds_per_frame: float = float("nan")
    mean_load: float = float("nan")
    wall_seconds: list[float] | None = None
    cpu_seconds: list[float] | None = None
    write_seconds: list[float] | None = None
    """Wall seconds per frame outside its simulation: writing it (splats, crease lines,
    PLY, nodes)."""


def run_scene(path: Path, frames: int | None, preview: bool, progress: Progress) -> Result:
    scene = load_scene(path)
    if preview:
        scene = scene.preview()
    sim = Simulation(scene)
    frames = frames or sim.model.frames
    records: list[dict] = []
    cpus: list[float] = []  # process CPU s per frame, writing the frame included
    loads: list[float] = []
    task = progress.add_task(path.stem, total=frames, name=path.stem)
    clock = [time.process_time()]
    wall_clock = [time.perf_counter()]
    between: list[float] = []  # wall s from one frame's report to the next

    def report(record):
        now, wall_now = time.process_time(), time.perf_counter()
        if records:
            cpus.append(now - clock[0])
            between.append(wall_now - wall_clock[0])
            loads.append(os.getloadavg()[0])
        clock[0], wall_clock[0] = now, wall_now
        records.append(record)
        progress.update(task, completed=record["frame"])

    status = "ok"
    try:
        sim.run(out_dir=scene.output_directory(), frames=frames, progress=report,
                command=f"benchmarks/paper_results.py {path}")
    except Exception as error:  # noqa: BLE001 — a blow-up is a result to report, not a crash
        status = f"stopped at frame {len(records)}: {error}"[:120]
    first, last = records[0], records[-1]
    walls = [r["wall_seconds"] for r in records[1:]]
    # a frame's report comes after it is written; the previous frame's writing and this
    # frame's steps lie between two reports
    writes = [b - w for b, w in zip(between, walls, strict=False)]
    return Result(
        scene=path.stem + (f" ({len(records) - 1} frames)" if frames != sim.model.frames else ""),
        frames=len(records) - 1,
        nodes=(first["nodes"], last["nodes"]), surfels=(first["surfels"], last["surfels"]),
        fronts_created=last["cracks_initiated"], merges=last["cracks_merges"],
        fragments=last["fragments"],
        seconds_per_frame=statistics.median(walls) if walls else float("nan"),
        mean_seconds_per_frame=statistics.fmean(walls) if walls else float("nan"), status=status,
        cpu_seconds_per_frame=statistics.median(cpus) if cpus else float("nan"),
        mean_cpu_seconds_per_frame=statistics.fmean(cpus) if cpus else float("nan"),
        mean_load=statistics.fmean(loads) if loads else float("nan"),
        wall_seconds=walls, cpu_seconds=cpus, write_seconds=writes,
    )


def _k(value: float) -> str:
    return f"{value / 1e3:.1f}k" if value >= 1e3 else f"{value:.0f}"


def _pair(values) -> str:
    return f"{_k(values[0])} / {_k(values[1])}"


def _median_mean(values) -> str:
    if not values:
        return "-"
    return f"{statistics.median(values):.2f} / {statistics.fmean(values):.2f}"


def rows(result: Result) -> list[str]:
    paper = PAPER.get(result.scene.split()[0])
    speedup = paper.seconds_per_frame / result.seconds_per_frame if paper else float("nan")
    target = paper.seconds_per_frame / TARGET_SPEEDUP if paper else float("nan")
    return [
        result.scene + (f" ({paper.figure})" if paper else ""),
        _pair(result.nodes) + (f"  [{_pair(paper.nodes)}]" if paper else ""),
        _pair(result.surfels) + (f"  [{_pair(paper.surfels)}]" if paper else ""),
        str(result.fronts_created), str(result.merges), str(result.fragments),
        f"{result.seconds_per_frame:.2f} / {result.mean_seconds_per_frame:.2f}"
        + (f"  [{paper.seconds_per_frame:g}]" if paper else ""),
        f"{result.cpu_seconds_per_frame:.2f} / {result.mean_cpu_seconds_per_frame:.2f}",
        _median_mean(result.write_seconds),
        f"{result.mean_load:.1f}",
        f"{speedup:.1f}x (target ≤ {target:.2g} s)" if paper else "-",
        result.status,
    ]


COLUMNS = ("scene", "nodes start / end [paper]", "surfels start / end [paper]",
           "fronts created", "merges", "fragments", "s/frame median / mean [paper]",
           "CPU s/frame median / mean (writing included)",
           "writing s/frame median / mean", "load",
           "speed-up vs paper (median)",
           "status")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", type=Path, help="default: scenes/paper/*.toml")
    parser.add_argument("--frames", type=int, help="frames per scene (default: the scene's)")
    parser.add_argument("--preview", action="store_true", help="reduced resolution")
    parser.add_argument("--markdown", action="store_true", help="also print a markdown table")
    parser.add_argument("--json", type=Path, help="results file (default: "
                        "runs/paper_results[-preview].json)")
    args = parser.parse_args()
    scenes = args.scenes or sorted((ROOT / "scenes" / "paper").glob("*.toml"))
    console = Console()
    columns = (TextColumn("{task.fields[name]}"), BarColumn(),
               TextColumn("frame {task.completed}/{task.total}"), TimeRemainingColumn())
    results = []
    with Progress(*columns, console=console) as progress:
        for path in scenes:
            results.append(run_scene(path, args.frames, args.preview, progress))
    threads = os.environ.get("PHYXEL_THREADS", "all")
    mode = "preview, " if args.preview else ""
    table = Table(title=f"the paper's results beside phyxel's ({mode}threads: {threads}; "
                        "paper values in brackets)")
    for column in COLUMNS:
        table.add_column(column, justify="right")
    for result in results:
        table.add_row(*rows(result))
    console.print(table)
    if args.markdown:
        print("| " + " | ".join(COLUMNS) + " |")
        print("|" + "---|" * len(COLUMNS))
        for result in results:
            print("| " + " | ".join(rows(result)) + " |")
    out = args.json or ROOT / "runs" / f"paper_results{'-preview' if args.preview else ''}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps([asdict(r) for r in results], indent=1))
    console.print(f"results written to {out}")


if __name__ == "__main__":
    main()
