"""grit: dexterous grasping learned from sparse taxonomy guidance."""

__version__ = "0.1.0"
