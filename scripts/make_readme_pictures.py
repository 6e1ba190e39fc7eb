"""Make the pictures of the README and of the documentation from the bundled Allegro power grasp.

    python scripts/make_readme_pictures.py            # writes docs/images/*.png (replacing them)

Every picture comes from the command line, as a user would make it:

* ``docs/images/allegro-power-scene.png``: ``powergrasp view allegro_right_hand contacts/allegro_power.yaml
  --solve --png ...`` (the hand's links, contacts, friction cones, optimal forces, the cylinder);
* ``docs/images/allegro-power-simulate.png``: ``powergrasp simulate allegro_right_hand
  contacts/allegro_power.yaml --plot ...`` (the controller over the file's load history);
* ``docs/images/fig6-scene.png``: the paper's fig. 6 hand with its optimal forces;
* ``docs/images/readme.png``: the first two side by side, the README's one picture.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMAGES = ROOT / "docs" / "images"

COMMANDS = {
    "allegro-power-scene.png": ["view", "allegro_right_hand", "contacts/allegro_power.yaml", "--solve", "--png"],
    "allegro-power-simulate.png": ["simulate", "allegro_right_hand", "contacts/allegro_power.yaml", "--plot"],
    "fig6-scene.png": ["view", "urdf/fig6_two_fingers.urdf", "contacts/fig6.yaml", "--solve", "--png"],
}


def powergrasp(args: list[str]) -> None:
    """Run ``powergrasp ARGS`` from the repository's root with the numpy kernels (the command line's default)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "powergrasp_cli", *args]
    print("powergrasp", " ".join(args), flush=True)
    subprocess.run(cmd, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL)


def side_by_side(left: Path, right: Path, out: Path) -> None:
    """One PNG with ``left`` and ``right`` next to each other, at the same height."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from powergrasp.output import open_output

    a, b = plt.imread(left), plt.imread(right)
    height = 5.0
    widths = [height * im.shape[1] / im.shape[0] for im in (a, b)]
    fig, axes = plt.subplots(1, 2, figsize=(sum(widths), height), gridspec_kw={"width_ratios": widths})
    for ax, im in zip(axes, (a, b)):
        ax.imshow(im)
        ax.set_axis_off()
    fig.subplots_adjust(left=0, right=1, top=1, bottom=0, wspace=0.02)
    with open_output(out, option="readme picture", overwrite=True) as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)


def main() -> int:
    IMAGES.mkdir(parents=True, exist_ok=True)
    for name, args in COMMANDS.items():
        powergrasp([*args, str(IMAGES / name), "--overwrite"])
    side_by_side(IMAGES / "allegro-power-scene.png", IMAGES / "allegro-power-simulate.png", IMAGES / "readme.png")
    print(f"wrote {', '.join(sorted([*COMMANDS, 'readme.png']))} in {IMAGES.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
