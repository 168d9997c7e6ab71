"""The scoring benchmark script runs end to end on a tiny case and its engines agree."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_scoring_tiny(tmp_path):
    out = tmp_path / "bench.json"
    cmd = [sys.executable, str(ROOT / "benchmarks" / "bench_scoring.py"), "--videos", "2", "--frames", "30",
           "--objects", "4", "--hostile-ids", "300", "--skip", "file", "cli", "--json", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    case = report["case"]
    for kind in ("reference", "fast", "fast_pool", "evaluate"):
        assert "error" not in case[kind], case[kind]
        assert case[kind]["seconds"] > 0 and case[kind]["peak_rss_mb"] > 0
        for key, value in case["reference"]["fields"].items():
            assert abs(case[kind]["fields"][key] - value) <= 1e-9, (kind, key)
    assert report["hostile"]["size"]["tracker_ids"] > 250
    assert "fast engine" in proc.stdout
