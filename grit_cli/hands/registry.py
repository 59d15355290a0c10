"""The hands grit ships: one folder of data per hand, grit_cli/hands/<name>/.

A hand folder holds hand.toml (the description: where its MJCF comes from, its actuators, links and
wrist; grit_cli/hands/description.py) and, optionally, grasps.toml (its built-in grasp template
definitions; grit_cli/taxonomy/definitions.py). A user's hand is a description file anywhere, with
its grasps.toml beside it if it has built-in grasps.
"""

from __future__ import annotations

from pathlib import Path

HANDS_DIR = Path(__file__).resolve().parent
DEFAULT_HAND = "shadow_hand"
DESCRIPTION_FILE = "hand.toml"
GRASPS_FILE = "grasps.toml"


def available_hands() -> list[str]:
    """Names of the hands the package ships."""
    return sorted(p.parent.name for p in HANDS_DIR.glob(f"*/{DESCRIPTION_FILE}"))


def description_file(name: str) -> Path | None:
    """The description file of a shipped hand, or None for a name the package does not know."""
    path = HANDS_DIR / name / DESCRIPTION_FILE
    return path if name in available_hands() else None


def grasps_file(description: Path) -> Path | None:
    """The grasp definitions beside a hand's description file, if it has any."""
    path = Path(description).parent / GRASPS_FILE
    return path if path.is_file() else None
