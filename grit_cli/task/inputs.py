"""What a grasping environment is built from: a hand, its grasp templates and an object split.

    inputs = load_inputs("shadow_hand", "ycb", split="train")
    env = GraspEnv(inputs.hand, inputs.templates, inputs.objects, task)

Every command that builds an environment (training, distillation, a policy's env, the benches) loads
them here, so a missing or invalid one fails the same way: one sentence naming the file and the fix.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from grit_cli.artifacts import hash_artifact
from grit_cli.errors import GritError


@dataclasses.dataclass
class Inputs:
    hand: Any  # HandDescription
    templates: list  # [Template], in command order
    objects: list  # [ObjectAsset] of the split, in set order
    objects_path: Path  # the object set's folder
    templates_path: Path  # the template folder

    def hashes(self) -> dict[str, str]:
        """Content hash of the object set and of the template folder, by path (a run's "inputs")."""
        return {str(self.objects_path): hash_artifact(self.objects_path),
                str(self.templates_path): hash_artifact(self.templates_path)}  # fmt: skip


def load_inputs(
    hand: str | Path,
    objects: str | Path,
    split: str = "all",
    taxonomy: str | Iterable[str | int] = "all",
    templates: str | Path | None = None,
) -> Inputs:
    """The object split (first: the cheapest check), the hand and its templates (`taxonomy`: "all" or
    slugs, Feix ids, names or template files; from `templates`, else taxonomies/<hand>/)."""
    from grit_cli.assets.objectset import load_object_set
    from grit_cli.hands import load_hand
    from grit_cli.taxonomy.templates import folder_for, load_templates

    objset = load_object_set(objects)
    objs = list(objset.split(split))
    if not objs:
        if split == "all":
            raise GritError(f"object set {objset.folder} has no objects: rebuild it with grit assets")
        raise GritError(f"object set {objset.folder} has no {split} objects: pick another --split")
    h = load_hand(hand)
    folder = Path(templates) if templates else folder_for(h)
    names = [taxonomy] if isinstance(taxonomy, str) else list(taxonomy)
    chosen = load_templates(h, "all" if names == ["all"] else names, folder=folder)
    return Inputs(h, chosen, objs, objset.folder, folder)
