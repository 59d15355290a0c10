"""The 30 Feix templates of the Shadow Hand: the rules they keep, the files, and `grit templates`."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import mujoco  # noqa: E402
import numpy as np
import pytest
from conftest import ROOT, ray_to_bodies, run_grit

from grit_cli.errors import GritError  # noqa: E402
from grit_cli.hands import load_hand  # noqa: E402
from grit_cli.hands.kinematics import self_penetration  # noqa: E402
from grit_cli.taxonomy import feix  # noqa: E402
from grit_cli.taxonomy import templates as tpl  # noqa: E402

COMMITTED = ROOT / "taxonomies" / "shadow_hand"


@pytest.fixture(scope="module")
def hand(menagerie_root):
    return load_hand("shadow_hand")


@pytest.fixture(scope="module")
def templates(hand):
    return tpl.load_templates(hand, folder=COMMITTED)


def test_all_30_load_and_validate(hand, templates):
    assert [t.feix_id for t in templates] == [t.id for t in feix.GRIT_TYPES]
    assert {t.name for t in templates} >= set(feix.PAPER_TABLE_I)
    for t in templates:
        assert tpl.problems(t, hand) == [], t.slug
        assert t.q_ref.shape == (hand.D,) and t.b.shape == (hand.L,) and t.p.shape == t.n.shape == (hand.L, 3)
        assert not t.custom and t.path.name == f"{t.slug}.json"


def test_q_ref_within_joint_limits(hand, templates):
    lim = hand.q_limits(hand.model())
    for t in templates:
        assert np.all(t.q_ref >= lim[:, 0]) and np.all(t.q_ref <= lim[:, 1]), t.slug


def test_no_self_penetration_at_q_ref(hand, templates):
    m = hand.model()
    d = mujoco.MjData(m)
    for t in templates:
        hand.set_q(m, d, t.q_ref)
        deepest = max((c[2] for c in self_penetration(hand, m, d)), default=0.0)
        assert deepest <= 1e-3, (t.slug, deepest)


def test_contact_points_lie_on_their_links_with_outward_normals(hand, templates):
    """p, n from the files, checked by rays against the link's own collision geoms at q_ref."""
    m = hand.model()
    d = mujoco.MjData(m)
    for t in templates:
        hand.set_q(m, d, t.q_ref)  # the hand root sits at the origin: hand frame = world frame
        for i in np.flatnonzero(t.b):
            assert np.linalg.norm(t.n[i]) == pytest.approx(1.0, abs=1e-5)
            bodies = {m.body(b).id for b in hand.link_bodies[i]}
            gap = ray_to_bodies(m, d, bodies, t.p[i] + 0.005 * t.n[i], -t.n[i])
            assert gap == pytest.approx(0.005, abs=5e-4), (t.slug, hand.link_keys[i])
        assert np.all(t.p[~t.b] == 0) and np.all(t.n[~t.b] == 0)


def test_pad_opposition_thumb_pad_faces_the_opposing_pads(hand, templates):
    pad = [t for t in templates if t.opposition == "pad"]
    assert len(pad) == 15
    for t in pad:
        thumb, fingers = tpl.opposing_pads(t, hand)
        assert thumb is not None and fingers, t.slug
        to_fingers = t.p[fingers].mean(axis=0) - t.p[thumb]
        assert t.n[thumb] @ to_fingers / np.linalg.norm(to_fingers) > 0.3, t.slug
        for i in fingers:
            to_thumb = t.p[thumb] - t.p[i]
            assert t.n[i] @ to_thumb / np.linalg.norm(to_thumb) > 0.0, (t.slug, hand.link_keys[i])
    # pinches close the gap: the thumb and index pads of a palmar pinch are a few centimetres apart
    pinch = next(t for t in templates if t.slug == "palmar_pinch")
    assert np.linalg.norm(pinch.p[hand.link_index("thdistal")] - pinch.p[hand.link_index("ffdistal")]) < 0.03
    # the rule bites: the same pinch with the thumb turned away from the index is rejected
    q = dict(zip(hand.actuator_keys, pinch.q_ref, strict=True), THJ5=-1.0)
    turned = tpl.build(hand, tpl.GraspDefinition(9, q, ("thdistal", "ffdistal")))
    assert any("thumb pad does not face" in p for p in tpl.problems(turned, hand))


def test_no_two_templates_nearly_identical(templates):
    closest = min(tpl.joint_distance(a, b) for i, a in enumerate(templates) for b in templates[i + 1 :])
    assert closest > tpl.MIN_JOINT_DISTANCE
    assert len({tuple(t.b) for t in templates}) >= 18  # contact structures differ too


def test_finger_group_comes_from_the_engaged_links(hand, templates):
    by = {t.slug: t for t in templates}
    assert by["tripod"].finger_group == "2-3" and by["palmar_pinch"].finger_group == "2-3"
    assert by["large_diameter"].finger_group == "4-5" and by["power_sphere"].finger_group == "4-5"
    for t in templates:
        digits = {hand.link_digit[i] for i in np.flatnonzero(t.b)} - {0}
        assert t.finger_group == ("2-3" if len(digits) <= 3 else "4-5")


def test_select_by_slug_id_or_name(hand):
    ts = tpl.load_templates(hand, ["tripod", 1, "Power Sphere", "24"], folder=COMMITTED)
    assert [t.feix_id for t in ts] == [1, 11, 14, 24]
    with pytest.raises(GritError, match="did you mean 'tripod'"):
        tpl.load_templates(hand, ["tripd"], folder=COMMITTED)


# ----------------------------------------------------------------------------- files and the CLI


def _copy(tmp_path: Path) -> Path:
    out = tmp_path / "taxonomies"
    shutil.copytree(COMMITTED, out / "shadow_hand")
    return out


def test_committed_files_match_the_package(tmp_path):
    r = run_grit("templates", "--check", "--json", "--quiet", "--out", str(ROOT / "taxonomies"))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["checked"] == 30


def test_write_is_deterministic_and_skips_when_up_to_date(tmp_path):
    out = tmp_path / "taxonomies"
    r = run_grit("templates", "--json", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["written"] == 30
    for f in sorted(COMMITTED.glob("*.json")):
        if f.name != "manifest.json":
            assert (out / "shadow_hand" / f.name).read_text() == f.read_text(), f.name
    r = run_grit("templates", "--json", "--quiet", "--out", str(out))
    assert json.loads(r.stdout)["skipped"] is True
    manifest = json.loads((out / "shadow_hand" / "manifest.json").read_text())
    assert manifest["artifact"] == "templates" and len(manifest["outputs"]) == 30


def test_check_fails_on_a_changed_file(tmp_path):
    out = _copy(tmp_path)
    f = out / "shadow_hand" / "tripod.json"
    data = json.loads(f.read_text())
    data["q_ref"][6] += 0.2
    f.write_text(json.dumps(data))
    r = run_grit("templates", "--check", "--out", str(out))
    assert r.returncode == 1
    assert "tripod.json differs from what the package writes (q_ref)" in r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    "mangle, message",
    [
        (lambda s: s[: len(s) // 2], "is not valid JSON"),
        (lambda s: s.replace('"b": [', '"b": [0, '), "'b' must have shape (16,), not (17,)"),
        (
            lambda s: re.sub(r'("q_ref": \[\s*)-?[0-9.e-]+', r"\1NaN", s, count=1),
            "'q_ref' holds nan at entry 0",
        ),
        (lambda s: s.replace('"q_ref"', '"qref"'), "has no 'q_ref'"),
    ],
)
def test_malformed_template_file_gives_one_clear_error(hand, tmp_path, mangle, message):
    out = _copy(tmp_path)
    f = out / "shadow_hand" / "lateral.json"
    f.write_text(mangle(f.read_text()))
    with pytest.raises(GritError) as e:
        tpl.load_templates(hand, folder=out / "shadow_hand")
    assert str(f) in e.value.message and message in e.value.message
    assert "run grit templates" in e.value.message


def test_custom_grasp_is_validated_added_and_loadable(hand, tmp_path):
    out = _copy(tmp_path)
    good = tmp_path / "mug_hook.toml"
    good.write_text(
        'name = "Mug Handle Hook"\nbased_on = 15\n'
        'engaged = ["ffmiddle", "ffdistal", "mfmiddle", "mfdistal"]\n'
        'description = "index and middle hooked through a mug handle"\n'
        "[q_ref]\nFFJ0 = 2.2\nMFJ0 = 2.2\nRFJ3 = 1.3\nRFJ0 = 2.2\nLFJ3 = 1.3\nLFJ0 = 2.2\nTHJ4 = 0.3\n"
    )
    r = run_grit("templates", "--out", str(out), "--add", str(good), "--json", "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["added"] == ["mug_handle_hook"]
    (t,) = tpl.load_templates(hand, ["mug_handle_hook"], folder=out / "shadow_hand")
    assert t.custom and t.feix_id == 15 and t.grasp_class == "power" and t.finger_group == "2-3"
    assert len(tpl.load_templates(hand, folder=out / "shadow_hand")) == 31
    assert run_grit("templates", "--check", "--quiet", "--out", str(out)).returncode == 0
    # the same rules apply: a finger driven through the palm is refused, nothing is written
    bad = tmp_path / "bad.toml"
    text = good.read_text().replace("Mug Handle Hook", "Bad Hook")
    bad.write_text(text.replace("FFJ0 = 2.2", "FFJ0 = 9.0"))
    r = run_grit("templates", "--out", str(out), "--add", str(bad))
    assert r.returncode == 2 and "FFJ0 = 9.0000 is outside" in r.stderr and "Traceback" not in r.stderr
    assert not (out / "shadow_hand" / "bad_hook.json").exists()
    # names that would become a hidden file or a path too long for the file system
    before = sorted(p.name for p in (out / "shadow_hand").iterdir())
    bad.write_text(
        good.read_text().replace("Mug Handle Hook", "Nan Hook").replace("FFJ0 = 2.2", "FFJ0 = nan")
    )
    r = run_grit("templates", "--out", str(out), "--add", str(bad))
    assert r.returncode == 2 and "FFJ0 = nan is not a finite angle" in r.stderr, r.stderr
    for name, message in (("!!!", "grasp name is empty"), ("x" * 300, "300 characters long")):
        bad.write_text(good.read_text().replace("Mug Handle Hook", name))
        r = run_grit("templates", "--out", str(out), "--add", str(bad))
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert sorted(p.name for p in (out / "shadow_hand").iterdir()) == before


def test_contact_sheet_renders_engaged_links_and_names(hand, templates, tmp_path):
    from grit_cli.errors import WorkFailed
    from grit_cli.taxonomy.render import ENGAGED_RGBA, contact_sheet

    path = tmp_path / "sheet.png"
    try:
        contact_sheet(hand, templates[:3], path, tile=(160, 180), columns=3)
    except WorkFailed as e:  # no OpenGL on this machine
        pytest.skip(e.message)
    from PIL import Image

    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    assert img.shape == (180 + 44, 3 * 160, 3)
    orange = np.all(np.abs(img - np.array(ENGAGED_RGBA[:3]) * 255) < 60, axis=-1)
    assert orange[:180].sum() > 500  # the engaged links are drawn, and drawn highlighted


def test_a_users_hand_gets_its_templates_through_add(hand, tmp_path):
    """A hand the package has no definitions for: an empty folder first, then the user's grasps."""
    mjcf = hand.source_files()[0]
    text = hand.path.read_text().replace('name = "shadow_hand"', 'name = "my_hand"')
    desc = tmp_path / "my_hand.toml"
    desc.write_text(text.replace('menagerie = "shadow_hand"\nentry = "right_hand"', f'mjcf = "{mjcf}"'))
    grasps = tmp_path / "grasps.toml"
    pinch = tpl.load_templates(hand, ["palmar_pinch"], folder=COMMITTED)[0].q_ref.tolist()
    grasps.write_text(
        '[[template]]\nname = "Two Finger Pinch"\nbased_on = 9\nengaged = ["thdistal", "ffdistal"]\n'
        "q_ref = " + json.dumps(pinch)
        + '\n[[template]]\nname = "Flat Hand"\nclass = "power"\nopposition = "palm"\nthumb = "adducted"\n'
        'vf2 = [2, 3, 4, 5]\nengaged = ["palm", "ffdistal", "mfdistal"]\n[template.q_ref]\n'
    )  # fmt: skip
    out = tmp_path / "taxonomies"
    r = run_grit("templates", "--hand", str(desc), "--out", str(out), "--add", str(grasps), "--json", "-q")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["written"] == 0 and summary["added"] == ["two_finger_pinch, flat_hand"]
    ts = tpl.load_templates(str(desc), folder=out / "my_hand")
    assert [t.slug for t in ts] == ["two_finger_pinch", "flat_hand"] and all(t.hand == "my_hand" for t in ts)
    assert run_grit("templates", "--hand", str(desc), "--out", str(out), "--check", "-q").returncode == 0
