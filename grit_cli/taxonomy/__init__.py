"""The Feix grasp taxonomy and the per-hand grasp templates built on it."""
