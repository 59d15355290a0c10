"""The action law (task/control.py): what a finger action does to the PD targets in each joint mode."""

import torch

from grit_cli.task.config import ActionConfig
from grit_cli.task.control import closing_action, joint_targets

LIMITS = torch.tensor([[-1.0, 1.0], [0.0, 2.0]])


def test_current_mode_is_the_papers_qbar_equals_q_plus_dq():
    q, prev, q_ref = torch.tensor([[0.5, 1.0]]), torch.tensor([[0.9, 1.9]]), torch.tensor([[0.0, 1.5]])
    a = torch.tensor([[1.0, -1.0]])
    cfg = ActionConfig(joint_mode="current", joint_scale=0.2)
    out = joint_targets(q, prev, q_ref, a, LIMITS, cfg)
    torch.testing.assert_close(out, torch.tensor([[0.7, 0.8]]))
    # a zero action puts the target on the joints: no torque is left to squeeze with
    torch.testing.assert_close(joint_targets(q, prev, q_ref, 0 * a, LIMITS, cfg), q)


def test_target_mode_integrates_within_the_lead_and_the_limits():
    cfg = ActionConfig(joint_mode="target", joint_scale=0.2, joint_lead=0.25)
    q, prev, q_ref = torch.tensor([[0.5, 1.0]]), torch.tensor([[0.6, 1.9]]), torch.zeros(1, 2)
    out = joint_targets(q, prev, q_ref, torch.tensor([[0.0, 0.0]]), LIMITS, cfg)
    torch.testing.assert_close(out, torch.tensor([[0.6, 1.25]]))  # zero action keeps the lead, clipped
    out = joint_targets(q, prev, q_ref, torch.tensor([[1.0, 1.0]]), LIMITS, cfg)
    torch.testing.assert_close(out, torch.tensor([[0.75, 1.25]]))
    q_top = torch.tensor([[0.95, 1.9]])
    out = joint_targets(q_top, q_top, q_ref, torch.tensor([[1.0, 1.0]]), LIMITS, cfg)
    torch.testing.assert_close(out, torch.tensor([[1.0, 2.0]]))  # the joint limits bound it


def test_template_mode_is_a_residual_on_q_ref():
    cfg = ActionConfig(joint_mode="template", joint_residual=0.5)
    q, prev, q_ref = torch.tensor([[0.5, 1.0]]), torch.tensor([[0.6, 1.9]]), torch.tensor([[0.2, 1.8]])
    torch.testing.assert_close(joint_targets(q, prev, q_ref, torch.zeros(1, 2), LIMITS, cfg), q_ref)
    out = joint_targets(q, prev, q_ref, torch.tensor([[-1.0, 1.0]]), LIMITS, cfg)
    torch.testing.assert_close(out, torch.tensor([[-0.3, 2.0]]))


def test_closing_action_drives_engaged_joints_past_q_ref_in_every_mode():
    q_open, q_ref = torch.tensor([[0.0, 0.0]]), torch.tensor([[0.4, 1.0]])
    active = torch.tensor([[True, False]])
    q = torch.tensor([[0.3, 0.2]])
    for cfg in (ActionConfig(joint_mode="current", joint_scale=0.2),
                ActionConfig(joint_mode="target", joint_scale=0.2),
                ActionConfig(joint_mode="template", joint_residual=0.6)):  # fmt: skip
        a = closing_action(q, q, q_ref, q_open, active, cfg, overshoot=0.3)
        goal = joint_targets(q, q, q_ref, a, torch.tensor([[-3.0, 3.0]] * 2), cfg)
        assert goal[0, 0] > q_ref[0, 0]  # the engaged joint presses on past the template
        assert (a.abs() <= 1).all()
