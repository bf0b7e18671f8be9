"""The example script runs (shortened) and writes its plot."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "fig2_growth.py"


def test_fig2_growth_writes_its_png(tmp_path):
    pytest.importorskip("matplotlib", reason="the example plots with matplotlib")
    out = tmp_path / "fig2.png"
    args = [sys.executable, str(EXAMPLE), "--equilibration", "1", "--duration", "2", "--out", str(out)]
    done = subprocess.run(args, capture_output=True, text=True, timeout=300, env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr
    assert f"wrote {out}" in done.stdout
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
