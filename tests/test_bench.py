"""The benchmark script runs (on tiny sizes): it cannot rot. How fast it is is `make bench`'s job."""

import json
import os
import subprocess
import sys

from support import REPO


def test_the_benchmarks_run_and_report_every_figure(tmp_path):
    out = tmp_path / "results.json"
    result = subprocess.run([sys.executable, str(REPO / "bench" / "bench.py"), "--tiny", "--runs", "1",
                             "--out", str(out)], capture_output=True, text=True, timeout=600,
                            env=dict(os.environ, HOME=str(tmp_path)))
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    results = json.loads(out.read_text())
    assert results["tiny"] and results["machine"]["cpu"]
    for key in ("median", "min", "max", "runs"):
        assert key in results["core"] and key in results["seek"]["uncached_s"]
    assert results["core"]["frames_per_second"] > 0 and results["memory"]["peak_rss_mb"]["median"] > 0
    rates = results["rates"]
    assert rates["rates"] == [24, 120] and rates["frame_growth"] == 5 and rates["cost_growth"] > 0
    assert set(rates["per_second_of_motion_s"]) == {"24", "120"}
    assert "a second of motion at 120 fps" in result.stdout
    hurdles = results["hurdles"]
    assert hurdles["hurdles"] == 1 and hurdles["total_s"]["median"] >= hurdles["prepare_s"]["median"] > 0
    assert "resolved and simulated" in result.stdout
    blender = results["blender"]
    for key in ("live_over_baked", "ours_over_nla", "ours_over_keyframe_insert"):
        assert blender[key] > 0
    assert "frame_set, live" in result.stdout and "machine:" in result.stdout
