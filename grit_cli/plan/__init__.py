"""Grasp selection (the paper's "Grasp Selection"): from an image and a task text to a grasp
configuration g = (taxonomy, wrist orientation), by a VLM over numbered candidate wrist axes
drawn on the image, or offline from the object's geometry and a measured success table."""

from grit_cli.plan.plan_file import load_plans, validate_plan
from grit_cli.plan.planner import PlanOptions, PlanResult, run_plan

__all__ = ["PlanOptions", "PlanResult", "load_plans", "run_plan", "validate_plan"]
