"""Hands: a description per hand (data), the floating-hand MjSpec built from it, and its kinematics."""

from grit_cli.hands.description import (
    DIGITS,
    ROOT_JOINT,
    WRIST_SITE,
    WRIST_TARGET,
    WRIST_WELD,
    HandDescription,
    Link,
    available_hands,
    load_hand,
)

__all__ = [
    "DIGITS",
    "ROOT_JOINT",
    "WRIST_SITE",
    "WRIST_TARGET",
    "WRIST_WELD",
    "HandDescription",
    "Link",
    "available_hands",
    "load_hand",
]
