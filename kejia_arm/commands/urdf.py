"""``kejia-arm urdf``: check the checked-in URDF files against the D-H model, or regenerate them."""

from __future__ import annotations

import argparse

from kejia_arm.cli import CommandOutput
from kejia_arm.paths import URDF_DIR
from kejia_arm.system.urdf_model import generated_files


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--write", action="store_true", help="regenerate the files in urdf/ from the D-H model")


def run(args: argparse.Namespace) -> CommandOutput:
    files = generated_files()
    stale = [n for n, t in files.items() if not (URDF_DIR / n).is_file() or (URDF_DIR / n).read_text() != t]
    if args.write:
        for n, t in files.items():
            (URDF_DIR / n).write_text(t)
        return CommandOutput({"written": sorted(files), "dir": str(URDF_DIR)}, f"regenerated {', '.join(sorted(files))} in {URDF_DIR}")
    ok = not stale
    text = "URDF files are up to date with the D-H model" if ok else f"out of date: {', '.join(stale)} (run kejia-arm urdf --write)"
    return CommandOutput({"dir": str(URDF_DIR), "stale": stale}, text, ok=ok, reason=text)
