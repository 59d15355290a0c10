import dataclasses

import pytest

from grit_cli.config import parse_overrides, resolve, to_dict
from grit_cli.errors import GritError


@dataclasses.dataclass(frozen=True)
class PPO:
    learning_rate: float = 1e-3
    """Adam step size."""
    num_epochs: int = 5
    clip: bool = True


@dataclasses.dataclass(frozen=True)
class Cfg:
    seed: int = 0
    name: str = "x"
    taxonomies: tuple[str, ...] = ("all",)
    ppo: PPO = dataclasses.field(default_factory=PPO)


def test_defaults_then_file_then_overrides(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("seed = 3\n[ppo]\nlearning_rate = 0.01\nnum_epochs = 2\n")
    cfg = resolve(Cfg, f, ["ppo.learning_rate=3e-4", 'taxonomies=["tripod", "lateral"]', "ppo.clip=false"])
    assert cfg.seed == 3
    assert cfg.ppo.learning_rate == pytest.approx(3e-4)
    assert cfg.ppo.num_epochs == 2
    assert cfg.ppo.clip is False
    assert cfg.taxonomies == ("tripod", "lateral")
    assert to_dict(cfg)["ppo"] == {"learning_rate": 3e-4, "num_epochs": 2, "clip": False}


def test_unknown_key_suggests_closest():
    with pytest.raises(GritError, match="did you mean 'ppo.learning_rate'"):
        resolve(Cfg, overrides=["ppo.learnig_rate=1"])
    with pytest.raises(GritError, match="unknown config key 'sed'.*did you mean 'seed'"):
        resolve(Cfg, overrides=["sed=1"])


def test_unknown_key_in_file_names_the_file(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[ppo]\nepochs = 3\n")
    with pytest.raises(GritError, match=r"unknown config key 'ppo.epochs' in .*c\.toml"):
        resolve(Cfg, f)


def test_type_errors():
    with pytest.raises(GritError, match="must be an integer"):
        resolve(Cfg, overrides=["seed=1.5"])
    with pytest.raises(GritError, match="must be a number"):
        resolve(Cfg, overrides=["ppo.learning_rate=fast"])
    with pytest.raises(GritError, match="not of the form key=value"):
        parse_overrides(["seed"])
    with pytest.raises(GritError, match="is a section"):
        resolve(Cfg, overrides=["ppo=3"])


def test_bad_toml_and_missing_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("seed = = 1")
    with pytest.raises(GritError, match="not valid TOML"):
        resolve(Cfg, f)
    with pytest.raises(GritError, match="does not exist"):
        resolve(Cfg, tmp_path / "nope.toml")


def test_stored_teacher_configs_from_before_obs_kind_read_as_they_trained():
    """Older runs stored w_mimic = 1 for every formulation; only naive-sum used it then."""
    from grit_cli.rl.config import TeacherConfig, from_dict

    for formulation, expect in (("rdg", None), ("graspxl", None), ("grit", None), ("naive-sum", 1.0)):
        stored = to_dict(TeacherConfig())
        del stored["task"]["obs"]["kind"]
        stored["task"]["reward"].update(formulation=formulation, w_mimic=1.0)
        r = from_dict(stored, "config.json").task.reward
        assert r.w_mimic == expect, formulation
        assert r.mimic_weight == (1.0 if formulation == "naive-sum" else 0.0)
    new = to_dict(TeacherConfig())
    new["task"]["reward"].update(formulation="rdg", w_mimic=0.5)  # a new run's choice is kept
    assert from_dict(new, "config.json").task.reward.mimic_weight == 0.5


def test_stored_configs_without_the_learnability_keys_read_as_they_trained():
    """A run stored before finger_kp_scale, reset.start, ... existed trained with their first values,
    whatever the defaults are now (the committed example teacher is one)."""
    import json
    from pathlib import Path

    from grit_cli.rl.config import LEGACY_TASK_VALUES, TeacherConfig, from_dict

    example = Path(__file__).parents[1] / "docs/examples/teacher_cpu_ycb6_2types/config.json"
    task = from_dict(json.loads(example.read_text())["config"], str(example)).task
    for (section, key), value in LEGACY_TASK_VALUES.items():
        assert getattr(getattr(task, section), key) == value, (section, key)
    new = to_dict(TeacherConfig())
    new["task"]["physics"]["finger_kp_scale"] = 3.0  # a stored value is kept
    assert from_dict(new, "config.json").task.physics.finger_kp_scale == 3.0


def test_a_resume_may_change_a_speed_only_key_but_no_physics():
    """noslip_block_dim and noslip_sweep run the same physics faster, so a resumed run may take them;
    noslip_iterations not."""
    from grit_cli.rl.config import TeacherConfig, changed_keys

    base = TeacherConfig()
    sets = ("task.physics.noslip_block_dim=64", "task.physics.noslip_sweep=thread")
    faster = resolve(TeacherConfig, None, sets, base=base)
    assert faster.task.physics.noslip_block_dim == 64 and faster.task.physics.noslip_sweep == "thread"
    assert changed_keys(base, faster) == []
    other = resolve(TeacherConfig, None, ("task.physics.noslip_iterations=1",), base=faster)
    assert changed_keys(base, other) == ["task.physics.noslip_iterations"]


def test_default_run_names_tell_the_baseline_variants_apart():
    from grit_cli.rl.config import TeacherConfig
    from grit_cli.rl.teacher import default_name
    from grit_cli.task.config import ObservationConfig, RewardConfig, TaskConfig

    opts = {"taxonomy": ("all",), "objects": "objects/ycb", "seed": 0}

    def name(obs=None, **reward):
        task = TaskConfig(obs=obs or ObservationConfig(), reward=RewardConfig(**reward))
        return default_name(opts, TeacherConfig(task=task))

    names = {
        name(formulation="grit"),
        name(ObservationConfig(bps=False), formulation="grit"),
        name(formulation="rdg"),
        name(ObservationConfig(kind="rdg"), formulation="rdg"),
        name(formulation="rdg", w_mimic=1.0),
        name(formulation="rdg", w_mimic=0.5),
    }
    assert len(names) == 6
    assert name(formulation="grit") == "teacher_ycb_all_grit_s0"


@pytest.mark.parametrize(
    "override, message",
    [
        ("run.keep_checkpoints=-1", "'run.keep_checkpoints' in --set must be zero or more, not -1"),
        ("ppo.learning_rate=nan", "'ppo.learning_rate' in --set must be a finite number"),
        ("ppo.learning_rate=inf", "must be a finite number"),
        ("ppo.learning_rate=0", "'ppo.learning_rate' in --set must be greater than 0"),
        ("ppo.num_steps_per_env=nan", "must be an integer, not nan"),
        ("task.physics.timestep=0", "must be greater than 0"),
        ("network.actor_hidden_dims=[256,0]", "must be greater than 0"),
        ("task.reward.gamma_m=-5", "must be zero or more"),
    ],
)
def test_every_teacher_key_rejects_nonsense_numbers(override, message):
    from grit_cli.rl.config import TeacherConfig

    with pytest.raises(GritError, match=message.replace("[", r"\[")):
        resolve(TeacherConfig, overrides=[override])


def test_signed_keys_take_negative_values_and_defaults_pass_their_own_checks():
    from grit_cli.config import check_options
    from grit_cli.eval.config import EvalConfig
    from grit_cli.rl.config import TeacherConfig, TrainTeacherOptions
    from grit_cli.rl.student_config import DistillConfig, DistillOptions
    from grit_cli.task.config import ProtocolConfig

    assert resolve(ProtocolConfig, overrides=["object_yaw_deg=-30"]).object_yaw_deg == -30.0
    # world coordinates and angles may be negative; CoACD's hull bound takes -1 for "none"
    from grit_cli.assets.options import AssetsOptions
    from grit_cli.plan.planner import PlanOptions

    plan = resolve(PlanOptions, overrides=["object_position=[-0.1, 0.2, 0.05]", "top_rolls_deg=[-45.0]"])
    check_options(plan)
    assert plan.object_position == (-0.1, 0.2, 0.05) and plan.top_rolls_deg == (-45.0,)
    assert resolve(AssetsOptions, overrides=["coacd.max_convex_hull=-1"]).coacd.max_convex_hull == -1
    with pytest.raises(GritError, match="must be at least -1"):
        resolve(AssetsOptions, overrides=["coacd.max_convex_hull=-2"])
    for cls in (TeacherConfig, DistillConfig, EvalConfig):
        every = [f"{k}={_toml(v)}" for k, v in _flat(to_dict(cls())).items() if v is not None]
        assert resolve(cls, overrides=every) == cls()  # every default passes its own check
    check_options(TrainTeacherOptions())
    with pytest.raises(GritError, match="--num-envs must be greater than 0, not 0"):
        check_options(TrainTeacherOptions(num_envs=0))
    with pytest.raises(GritError, match="--bc-iterations must be greater than 0"):
        check_options(DistillOptions(bc_iterations=0))


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _toml(v):
    import json

    return json.dumps(v) if not isinstance(v, bool) else str(v).lower()


def test_cli_options_and_overrides_fail_in_one_sentence(tmp_path, grit_inproc):
    for args, message in (
        (["--num-envs", "0"], "--num-envs must be greater than 0, not 0"),
        (["--taxonomy", ","], "names no grasp type"),
        (["--set", "run.keep_checkpoints=-1"], "must be zero or more"),
    ):
        code, _, err = grit_inproc(
            "train-teacher", "--objects", "nowhere", "--device", "cpu", *args, cwd=tmp_path
        )
        assert code == 2 and message in err and "Traceback" not in err, err
        assert len(err.strip().splitlines()) == 1
        assert not (tmp_path / "runs").exists()
