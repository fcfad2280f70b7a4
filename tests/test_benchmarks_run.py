"""Every benchmark script still runs (tiny sizes; nothing is timed or judged here).

The benchmarks are scripts, not tests: their figures are measured by hand and reported in
the README. A refactor can break a script silently (``bench_step``'s breakdown and ablation
did once), so each one is run here once with the smallest arguments it takes and must exit
0. ``bench_mujoco`` needs the ``bench`` extra (MuJoCo) and is run only where it is installed.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
TINY = {
    "bench_step.py": ["--repeats", "1", "--duration", "0.02", "--no-paper"],
    "bench_check.py": ["--sizes", "8"],
    "bench_cli_start.py": ["--repeats", "1"],
    "bench_footprint.py": [],
    "bench_first_run.py": ["--warm", "--duration", "0.05"],
    "bench_csv_reference.py": ["--rows", "200", "--dense-rows", "200", "--repeats", "1"],
    "bench_memory.py": ["--robot", "twolink", "--duration", "0.05"],
    "bench_scaling.py": ["--repeats", "1", "--duration", "0.01", "--sizes", "2", "7"],
    "bench_sweep.py": ["--runs", "2", "--duration", "0.01", "--workers", "2", "--no-dask"],
    "bench_taskspace.py": ["--repeats", "1", "--duration", "0.01"],
    "bench_presets.py": ["--repeats", "1", "--duration", "0.01"],
    "bench_mujoco.py": ["--repeats", "1", "--duration", "0.01"],
    "bench_identify.py": ["--repeats", "1", "--duration", "3"],
}


def test_every_benchmark_script_is_listed():
    assert sorted(TINY) == sorted(p.name for p in BENCHMARKS.glob("bench_*.py"))


@pytest.mark.parametrize("script", sorted(TINY))
def test_benchmark_script_runs(script, tmp_path):
    if script == "bench_mujoco.py" and importlib.util.find_spec("mujoco") is None:
        pytest.skip("needs the bench extra (MuJoCo)")
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    run = subprocess.run([sys.executable, str(BENCHMARKS / script), *TINY[script]], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.strip(), "the benchmark printed nothing"
