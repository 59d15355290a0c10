"""The episode outcome without physics: the measurement table, success, precision, MJE, terminations."""

import math

import torch

from grit_cli.task.config import EpisodeConfig
from grit_cli.task.episode import (
    MEASUREMENTS,
    TRIAL_KEYS,
    TYPE_KEYS,
    EpisodeTracker,
    contact_precision,
    dropped,
    mean_mje,
    succeeded,
    untouched,
)


def test_every_measurement_has_a_value_and_the_readers_take_theirs_from_the_table():
    from grit_cli.eval.metrics import SUMMARIZED, Rates
    from grit_cli.eval.trials import COLUMNS
    from grit_cli.rl.metrics import EPISODE_SUMS

    tracker = EpisodeTracker(3, 2, EpisodeConfig(), 0.3, "cpu")
    values = tracker.measure(torch.tensor([1, 2, 3]), torch.zeros(3, dtype=torch.bool))
    assert list(values) == [m.name for m in MEASUREMENTS] == list(tracker.last_episode)
    assert set(TRIAL_KEYS) <= set(COLUMNS) and TYPE_KEYS == (
        "success",
        "lift_height",
        "alpha_mimic",
        "r_o",
        "squeeze",
    )
    assert EPISODE_SUMS == ("count", "success", "precision", "precision_count", "mje", "mje_count",
                            "lift_height", "failed", "squeeze", "success_2_3", "count_2_3")  # fmt: skip
    empty = Rates.empty().to_json()
    assert set(empty) == {"n", "success", "precision", "n_precision", "mje", "n_mje", "lift_height", "failed",
                          "success_ci95"}  # fmt: skip
    assert {m.name for m in SUMMARIZED} == {"success", "precision", "mje", "lift_height", "failed"}


def test_success_takes_the_whole_hold_in_control_steps():
    ep = EpisodeConfig()
    steps = math.ceil(ep.success_hold / ep.control_dt)
    hold = torch.zeros(1)
    for _ in range(steps - 1):
        hold = hold + ep.control_dt
    assert not succeeded(hold, ep)
    assert succeeded(hold + ep.control_dt, ep)  # a float32 sum a hair under success_hold still counts


def test_precision_and_mje_are_undefined_without_contact_or_hold():
    p = contact_precision(torch.tensor([2.0, 0.0]), torch.tensor([3.0, 0.0]))
    assert p[0] == torch.tensor(2.0 / 3.0) and torch.isnan(p[1])
    m = mean_mje(torch.tensor([0.4, 0.0]), torch.tensor([4.0, 0.0]))
    assert torch.allclose(m[0], torch.tensor(0.1)) and torch.isnan(m[1])


def test_early_stop_terminations():
    ep = EpisodeConfig()
    steps = torch.tensor([10, 10, 11])
    assert untouched(steps, 10, torch.tensor([0.0, 1.0, 0.0])).tolist() == [True, False, False]
    height = torch.tensor([0.0, 0.0, 0.06])
    contacts = torch.tensor([0.0, 2.0, 0.0])
    assert dropped(steps, 10, height, contacts, ep).tolist() == [True, False, False]


def test_the_tracker_forgets_a_world_that_starts_over():
    ep = EpisodeConfig()
    tracker = EpisodeTracker(2, 1, ep, 0.3, "cpu")
    c, b = torch.ones(2, 3), torch.tensor([[1.0, 1.0, 0.0]] * 2)
    q = torch.zeros(2, 4)
    terms = {"alpha_mimic": torch.ones(2), "r_o": torch.ones(2)}
    tracker.update(torch.full((2,), ep.success_height), torch.zeros(2, dtype=torch.bool), c, b, q, q, terms)
    tracker.reset(torch.tensor([True, False]))
    v = tracker.measure(torch.tensor([1, 1]), torch.zeros(2, dtype=torch.bool))
    assert torch.isnan(v["precision"][0]) and v["precision"][1] == torch.tensor(2.0 / 3.0)
    assert v["alpha_mimic"].tolist() == [0.0, 1.0] and v["lift_height"][1] == torch.tensor(ep.success_height)


def test_the_tracker_records_squeeze_when_told_and_forgets_it_on_reset():
    tracker = EpisodeTracker(2, 1, EpisodeConfig(), 0.3, "cpu")
    tracker.grip(torch.tensor([True, False]), torch.tensor([7.0, 9.0]))
    tracker.grip(torch.tensor([False, False]), torch.tensor([1.0, 1.0]))  # not the grasp phase's end
    assert tracker.measure(torch.tensor([50, 50]), torch.zeros(2, dtype=torch.bool))["squeeze"].tolist() == [
        7,
        0,
    ]
    tracker.reset(torch.tensor([True, False]))
    assert tracker.squeeze.tolist() == [0.0, 0.0]


def test_an_episode_begun_part_way_is_measured_but_left_out_of_the_sums():
    """Training starts (and every resume restarts) with random episode lengths: those first episodes
    count neither as successes nor as failures, and the world's next episode counts again."""
    ep = EpisodeConfig()
    tracker = EpisodeTracker(2, 1, ep, 0.3, "cpu")
    c, b, q = torch.ones(2, 3), torch.tensor([[1.0, 1.0, 0.0]] * 2), torch.zeros(2, 4)
    terms = {"alpha_mimic": torch.ones(2), "r_o": torch.ones(2)}
    tracker.start_partway(torch.tensor([True, False]))
    up = torch.full((2,), ep.success_height)
    for _ in range(math.ceil(ep.success_hold / ep.control_dt)):
        tracker.update(up, torch.zeros(2, dtype=torch.bool), c, b, q, q, terms)
    done, tax = torch.ones(2, dtype=torch.bool), torch.zeros(2, dtype=torch.long)
    tracker.end(done, torch.zeros(2, dtype=torch.bool), torch.tensor([60, 60]), tax)
    sums = tracker.sums(done, torch.zeros(2, dtype=torch.bool))
    assert tracker.last_episode["success"].tolist() == [1.0, 1.0]  # both measured (an eval reads these)
    assert sums["count"] == 1 and sums["success"] == 1 and tracker.type_sums[0, 0] == 1
    tracker.reset(done)  # both start over from step 0
    tracker.end(done, torch.zeros(2, dtype=torch.bool), torch.tensor([1, 1]), tax)
    assert tracker.sums(done, torch.zeros(2, dtype=torch.bool))["count"] == 2
