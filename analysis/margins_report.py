"""Margins report of the paper's loop at steady state (thin wrapper of the study).

Usage: ``python analysis/margins_report.py [OUT_DIR]`` (default ``results/margins``).
"""

from __future__ import annotations

import sys

from ftcblocks.studies.margins import run

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "results/margins"
    result = run(out)
    print(f"wrote {len(result['files'])} files to {out} ({result['wall_time_s']:.1f} s)")
