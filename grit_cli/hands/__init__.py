"""Hands: one folder of data per hand (registry.py), its description, the floating-hand MjSpec built from it,
and its kinematics."""

from grit_cli.hands.description import HandDescription, Link, load_hand
from grit_cli.hands.names import DIGITS, ROOT_JOINT, WRIST_SITE, WRIST_TARGET, WRIST_WELD
from grit_cli.hands.registry import DEFAULT_HAND, available_hands

__all__ = [
    "DEFAULT_HAND",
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
