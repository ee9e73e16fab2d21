#!/usr/bin/env python3
"""Regenerate the Python LCM types from lcmtypes/*.lcm with the lcm-gen shipped in the lcm wheel.

    python tools/gen_lcm.py            # writes lcmtypes/*.py and lcmtypes/__init__.py
    python tools/gen_lcm.py --out DIR  # writes DIR/lcmtypes/... (used by the freshness test)
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def lcm_gen_executable() -> str:
    """The lcm-gen next to this interpreter (the wheel's), else the one on PATH."""
    local = Path(sys.executable).parent / "lcm-gen"
    found = str(local) if local.exists() else shutil.which("lcm-gen")
    if not found:
        raise SystemExit("lcm-gen not found: install the lcm wheel (pip install lcm)")
    return found


def generate(out_root: Path) -> Path:
    """lcm-gen appends to an existing __init__.py, so it is removed first and written whole."""
    init = out_root / "lcmtypes" / "__init__.py"
    if init.exists():
        init.unlink()
    sources = sorted(str(p) for p in (ROOT / "lcmtypes").glob("*.lcm"))
    subprocess.run([lcm_gen_executable(), "--python", "--ppath", str(out_root), *sources], check=True)
    return out_root / "lcmtypes"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT, help="package root to write into")
    print(f"wrote {generate(parser.parse_args().out)}")


if __name__ == "__main__":
    main()
