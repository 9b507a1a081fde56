"""`make bench`: the speed figures, measured, with the machine they come from.

Each figure is the median of ``--runs`` runs with their min and max. Writes bench/results.json
(or ``--out``) and prints a table. ``--tiny`` runs every benchmark on small sizes, for the test
that keeps this script from rotting; its figures mean nothing.

    .venv/bin/python bench/bench.py [--runs 5] [--tiny] [--out bench/results.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
# The core's figures are for one core: numpy's BLAS gets one thread (read when numpy loads), and
# the core's benchmarks run pinned to one CPU.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import numpy as np  # noqa: E402

from dog_gait.core.course import load_course  # noqa: E402
from dog_gait.core.prepare import prepare  # noqa: E402
from dog_gait.core.simulation import BETWEEN_BLOCKS, BLOCK, Simulation  # noqa: E402


def spread(times) -> dict:
    return {"median": statistics.median(times), "min": min(times), "max": max(times), "runs": len(times)}


def timed(function, runs) -> dict:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return spread(times)


def long_course(minutes: float) -> dict:
    """A trot with turns and changes of joint ratio and period every 20 s."""
    keys, t = [], 20.0
    while t < minutes * 60.0 - 1.0:
        n = len(keys)
        keys.append({"time": t, "turn": (15.0, -10.0, 0.0)[n % 3], "alpha": (1.1, 0.9, 1.0)[n % 3],
                     "period": (0.45, 0.55, 0.5)[n % 3]})
        t += 20.0
    return {"fps": 30, "duration": minutes * 60.0, "gait": "trot", "keys": keys}


TINY_HURDLES = {"gait": "gallop", "duration": 5.0, "hurdles": [{"distance": 9.0, "height": 0.3}]}


def write_course(course: dict, folder: Path) -> Path:
    folder.mkdir(exist_ok=True)
    path = folder / "course.json"
    path.write_text(json.dumps(course))
    return path


def bench_core(path: Path, runs: int) -> dict:
    course = load_course(path)
    result = timed(lambda: Simulation(prepare(load_course(path))).run(), runs)
    result["frames"] = course.frame_count
    result["frames_per_second"] = course.frame_count / result["median"]
    result["times_real_time"] = course.duration / result["median"]
    return result


def bench_hurdle_course(path: Path, runs: int) -> dict:
    """A hurdle course from its file to all its poses: resolving it (its plan, steering and stop)
    and simulating it, each timed on its own, its lookup tables built before."""
    prepare(load_course(path))
    times = {"prepare_s": [], "simulate_s": []}
    for _ in range(runs):
        start = time.perf_counter()
        course = prepare(load_course(path))
        middle = time.perf_counter()
        Simulation(course).run()
        times["prepare_s"].append(middle - start)
        times["simulate_s"].append(time.perf_counter() - middle)
    total = [a + b for a, b in zip(times["prepare_s"], times["simulate_s"])]
    course = load_course(path)
    return {"course": path.name, "hurdles": len(course.hurdles), "total_s": spread(total),
            **{name: spread(values) for name, values in times.items()}}


def bench_rates(folder: Path, minutes: float, runs: int, rates=(24, 120)) -> dict:
    """The core's cost per second of motion at each frame rate of ``rates``, the runs of one rate
    and the other alternating (the machine's speed drifts): how it grows with the frame rate."""
    paths = {}
    for fps in rates:
        (folder / str(fps)).mkdir()
        paths[fps] = write_course({**long_course(minutes), "fps": fps}, folder / str(fps))
    times = {fps: [] for fps in rates}
    for _ in range(runs):
        for fps in rates:
            times[fps].append(timed(lambda: Simulation(prepare(load_course(paths[fps]))).run(), 1)["median"])
    duration = minutes * 60.0
    per_second = {fps: spread([t / duration for t in values]) for fps, values in times.items()}
    low, high = rates[0], rates[-1]
    return {"rates": list(rates), "per_second_of_motion_s": {str(fps): figure for fps, figure in per_second.items()},
            "cost_growth": per_second[high]["median"] / per_second[low]["median"], "frame_growth": high / low}


def bench_seek(path: Path, runs: int, samples: int = 200) -> dict:
    """The cost of posing a frame not posed before (its block, or for a frame between the
    engine's samples its run of blocks, with the legs solved again) and of one posed already, at
    random frames of the course at ``path``."""
    simulation = Simulation(prepare(load_course(path)))
    frames = np.random.default_rng(1).integers(0, simulation.frame_count, samples)
    uncached, cached = [], []
    for _ in range(runs):
        start = time.perf_counter()
        for frame in frames:
            # Forget every posed block, the engine's too (a frame on a sample is the engine's).
            for posing in (simulation, simulation.engine):
                posing._posed_blocks[:] = False
            simulation.pose(int(frame))
        uncached.append((time.perf_counter() - start) / samples)
        for frame in frames:
            simulation.pose(int(frame))
        start = time.perf_counter()
        for frame in frames:
            simulation.pose(int(frame))
        cached.append((time.perf_counter() - start) / samples)
    return {"fps": float(simulation.fps), "uncached_s": spread(uncached), "cached_s": spread(cached)}


def bench_tables(runs: int, gaits) -> dict:
    from dog_gait.core import tables
    from dog_gait.core.course import parse_course

    course = parse_course({})
    out = {}
    for gait in gaits:
        times = []
        for _ in range(runs):
            with tempfile.TemporaryDirectory() as cache:
                os.environ["DOG_GAIT_CACHE"] = cache
                start = time.perf_counter()
                tables.gait_table(course.rig, course.gaits, gait)
                times.append(time.perf_counter() - start)
        out[gait] = spread(times)
    os.environ.pop("DOG_GAIT_CACHE", None)
    return out


_MEMORY = """
import resource, sys
sys.path.insert(0, {repo!r})
from dog_gait.core.course import load_course
from dog_gait.core.prepare import prepare
from dog_gait.core.simulation import Simulation
Simulation(prepare(load_course({path!r}))).run()
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def bench_memory(path: Path, runs: int) -> dict:
    peaks = []
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", _MEMORY.format(repo=str(REPO), path=str(path))],
                             check=True, capture_output=True, text=True).stdout
        peaks.append(int(out.split()[-1]) / 1024.0)       # ru_maxrss is in KiB on Linux
    return {"peak_rss_mb": spread(peaks)}


_BLENDER = r"""
import json, sys, time
sys.path.insert(0, {repo!r})
import bpy
import numpy as np
from dog_gait.blender import register, unregister
register()
try:
    frames, runs = {frames}, {runs}
    scene = bpy.context.scene
    def fresh():
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.frame_start, scene.frame_end = 1, frames
        bpy.ops.dog_gait.add_dog()
        return scene, bpy.context.active_object
    def play(scene):
        start = time.perf_counter()
        for frame in range(1, frames + 1):
            scene.frame_set(frame)
        return (time.perf_counter() - start) / frames
    live, baked, ours, nla, insert = [], [], [], [], []
    for _ in range(runs):
        scene, dog = fresh()
        dog.dog_gait.live = True
        scene.frame_set(1)                       # the simulation runs once and is cached
        live.append(play(scene))
        start = time.perf_counter()
        bpy.ops.dog_gait.bake()
        ours.append(time.perf_counter() - start)
        baked.append(play(scene))
        # Blender's own bake of the same live rig, with visual keying.
        scene, dog = fresh()
        dog.dog_gait.live = True
        scene.frame_set(1)
        dog.select_set(True)
        bpy.context.view_layer.objects.active = dog
        bpy.ops.object.mode_set(mode="POSE")
        bpy.ops.pose.select_all(action="SELECT")
        start = time.perf_counter()
        bpy.ops.nla.bake(frame_start=1, frame_end=frames, only_selected=False, visual_keying=True,
                         use_current_action=False, bake_types={{"POSE"}})
        nla.append(time.perf_counter() - start)
        bpy.ops.object.mode_set(mode="OBJECT")
        # A per-key keyframe_insert loop over the live pose.
        scene, dog = fresh()
        dog.dog_gait.live = True
        start = time.perf_counter()
        for frame in range(1, frames + 1):
            scene.frame_set(frame)
            for bone in dog.pose.bones:
                bone.keyframe_insert("rotation_quaternion", frame=frame)
            dog.pose.bones[0].keyframe_insert("location", frame=frame)
        insert.append(time.perf_counter() - start)
    print("BENCH " + json.dumps(dict(live=live, baked=baked, ours=ours, nla=nla, insert=insert,
                                     blender=bpy.app.version_string)))
finally:
    unregister()
"""


def bench_blender(frames: int, bake_frames: int, runs: int) -> dict:
    with tempfile.TemporaryDirectory() as home:
        code = _BLENDER.format(repo=str(REPO), frames=max(frames, bake_frames), runs=runs)
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                             env=dict(os.environ, HOME=home)).stdout
    data = json.loads(next(line for line in out.splitlines() if line.startswith("BENCH "))[6:])
    live, baked = spread(data["live"]), spread(data["baked"])
    ours, nla, insert = spread(data["ours"]), spread(data["nla"]), spread(data["insert"])
    return {
        "blender": data["blender"],
        "frames": max(frames, bake_frames),
        "frame_set_live_s": live, "frame_set_baked_s": baked,
        "live_over_baked": live["median"] / baked["median"],
        "bake_ours_s": ours, "bake_nla_s": nla, "bake_keyframe_insert_s": insert,
        "ours_over_nla": ours["median"] / nla["median"], "ours_over_keyframe_insert": ours["median"] / insert["median"],
    }


def machine() -> dict:
    model = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import scipy

    return {"cpu": model, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "platform": platform.platform(),
            "core_benchmarks": "pinned to one CPU, BLAS on one thread"}


def table(results: dict) -> str:
    core, seek, blender = results["core"], results["seek"], results["blender"]
    rows = [
        ("core: %d-frame course, course file to all poses" % core["frames"], core, "s",
         f"{core['frames_per_second']:,.0f} frames/s, {core['times_real_time']:.0f}x real time"),
    ]
    rates = results["rates"]
    low, high = (str(fps) for fps in (rates["rates"][0], rates["rates"][-1]))
    rows += [(f"core: a second of motion at {fps} fps", rates["per_second_of_motion_s"][fps], "ms",
              "" if fps == low else f"{rates['cost_growth']:.2f}x the cost at {low} fps for "
                                    f"{rates['frame_growth']:g}x the frames")
             for fps in (low, high)]
    hurdles = results["hurdles"]
    rows += [(f"hurdles: {hurdles['course']} ({hurdles['hurdles']}), resolved and simulated", hurdles["total_s"], "s",
              f"resolved {hurdles['prepare_s']['median']:.2f} s, simulated {hurdles['simulate_s']['median']:.2f} s")]
    rows += [
        ("seek: an uncached frame", seek["uncached_s"], "ms", "30 fps, every frame a sample"),
        ("seek: a cached frame", seek["cached_s"], "us", ""),
        ("seek: an uncached frame at 24 fps", results["seek_between"]["uncached_s"], "ms",
         f"4 in 5 between samples: {BLOCK * BETWEEN_BLOCKS} frames' legs solved"),
    ]
    rows += [(f"table: {gait}, cold cache", figure, "s", "") for gait, figure in results["tables"].items()]
    rows += [
        ("frame_set, live", blender["frame_set_live_s"], "ms", f"{blender['live_over_baked']:.2f}x baked"),
        ("frame_set, baked Action", blender["frame_set_baked_s"], "ms", ""),
        ("bake %d frames: ours" % blender["frames"], blender["bake_ours_s"], "s",
         f"{blender['ours_over_nla']:.3f}x nla.bake, {blender['ours_over_keyframe_insert']:.3f}x keyframe_insert"),
        ("bake: bpy.ops.nla.bake (visual keying)", blender["bake_nla_s"], "s", ""),
        ("bake: keyframe_insert loop", blender["bake_keyframe_insert_s"], "s", ""),
        ("memory: peak RSS of the core course", results["memory"]["peak_rss_mb"], "MB", ""),
    ]
    scale = {"s": 1.0, "ms": 1e3, "us": 1e6, "MB": 1.0}
    lines = [f"{'benchmark':48} {'median':>10} {'min':>10} {'max':>10}  unit  notes"]
    for name, figure, unit, note in rows:
        k = scale[unit]
        lines.append(f"{name:48} {figure['median'] * k:10.3f} {figure['min'] * k:10.3f} {figure['max'] * k:10.3f}"
                     f"  {unit:4}  {note}")
    m = results["machine"]
    lines.append(f"machine: {m['cpu']} ({m['cores']} cores); Python {m['python']}, numpy {m['numpy']}, "
                 f"Blender {blender['blender']}; core, seek and tables {m['core_benchmarks']}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--tiny", action="store_true", help="small sizes, to check that it runs")
    parser.add_argument("--out", default=str(REPO / "bench" / "results.json"))
    args = parser.parse_args(argv)
    minutes, frames, bake_frames = (0.1, 20, 20) if args.tiny else (10.0, 500, 1000)
    gaits = ("trot",) if args.tiny else ("walk", "trot", "pace", "gallop")
    with tempfile.TemporaryDirectory() as folder:
        path = write_course(long_course(minutes), Path(folder))
        results = {"machine": machine(), "tiny": args.tiny}
        cpus = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {min(cpus)})
        print("bench: core simulation (one core)", flush=True)
        results["core"] = bench_core(path, args.runs)
        print("bench: a hurdle course, resolved and simulated (one core)", flush=True)
        hurdles = write_course(TINY_HURDLES, Path(folder) / "hurdles") if args.tiny else REPO / "demo" / "agility.json"
        results["hurdles"] = bench_hurdle_course(hurdles, args.runs)
        print("bench: the core at 24 and 120 fps (one core)", flush=True)
        results["rates"] = bench_rates(Path(folder), 0.1 if args.tiny else 2.0, args.runs)
        print("bench: seek (one core)", flush=True)
        results["seek"] = bench_seek(path, args.runs)
        (Path(folder) / "between").mkdir()
        between = write_course({**long_course(minutes), "fps": 24}, Path(folder) / "between")
        results["seek_between"] = bench_seek(between, args.runs, samples=40)
        print("bench: lookup tables (one core)", flush=True)
        results["tables"] = bench_tables(args.runs, gaits)
        print("bench: memory", flush=True)
        results["memory"] = bench_memory(path, args.runs)
        os.sched_setaffinity(0, cpus)
        print("bench: Blender playback and bake", flush=True)
        results["blender"] = bench_blender(frames, bake_frames, args.runs)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    print(table(results))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
