"""Regenerate docs/images/viewer.png, the screenshot of docs/viewer.md, with the headless viewer.

    python docs/make_viewer_screenshot.py            # needs suzanne.obj (SOFTRASTER_MESH_PATH)

Runs ``softraster view`` on the report's monkey with the Z'-buffer program (so the depth curves
show) under $DISPLAY, or under ``xvfb-run`` when no display is set, and writes the window, the
panels and the state beside it (docs/images/viewer.png, viewer_state.json). Exit status that of
``softraster view`` (0: the panels agree within softraster compare's tolerances).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
IMAGES = os.path.join(HERE, "images")
#: The view shown: the monkey turned a little, the report's near and far, its Z'-buffer.
ARGUMENTS = ["scenes/fig10_monkey_shading.toml", "--shading", "linear_depth", "--rotate", "0", "25", "0",
             "--near", "1.5", "--far", "6", "--window", "1280x800", "--frames", "5", "--inspect", "150", "200"]


def main() -> int:
    os.makedirs(IMAGES, exist_ok=True)
    with tempfile.TemporaryDirectory() as panels:
        command = [sys.executable, "-m", "softraster", "view", *ARGUMENTS,
                   "--screenshot", os.path.join(IMAGES, "viewer.png"), "--panels-out", panels,
                   "--state-out", os.path.join(IMAGES, "viewer_state.json")]
        if not os.environ.get("DISPLAY"):
            if shutil.which("xvfb-run") is None:
                sys.exit("no DISPLAY and no xvfb-run (Debian: apt-get install xvfb xauth)")
            command = ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", *command]
        return subprocess.run(command, cwd=os.path.dirname(HERE)).returncode


if __name__ == "__main__":
    sys.exit(main())
