"""The prompts a VLM teacher sends: the paper's appendix texts by default, overridable per task.

* ``PAPER_TASK_DESCRIPTIONS``: the appendix "Task Prompts" (drawer open, door close, button press).
* ``PAPER_GOAL_PROMPT``: the appendix "Goal Prompt"; ``{task_description}`` marks where the
  paper writes "[task description]".  Used by PL, BT-Kwise and BT-Pairwise.
* ``PAPER_RLVLMF_ANALYSIS_PROMPT`` / ``PAPER_RLVLMF_SELECTION_PROMPT``: the appendix
  "RL-VLM-F Prompt" (visual analysis, then preference selection).  In the analysis prompt
  ``{image_1}`` and ``{image_2}`` mark where the paper shows "[Image 1]" and "[Image 2]":
  the images are inserted there.

Other tasks get a description derived from the task name (:func:`derive_description`).
A YAML or JSON file (``TeacherConfig.prompts_file``) overrides any of these::

    goal_prompt: "The goal is to {task_description}. ..."
    format_instruction: "..."           # free-text mode only; {k} is the number of images
    rlvlmf_analysis_prompt: "..."       # must contain {image_1}, {image_2}, {task_description}
    rlvlmf_selection_prompt: "..."      # must contain {stage_1_response}
    tasks:
      drawer-open: "open the drawer ..."

``TeacherConfig.task_description`` overrides the description of the run's task.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Optional

from rankrl.errors import ConfigError, parse_error_line
from rankrl.task_names import short_name

PAPER_TASK_DESCRIPTIONS: dict[str, str] = {
    "drawer-open": (
        "Open the drawer by pulling it outward; prefer the image in which the drawer is visibly farther open."
    ),
    "door-close": (
        "Close the dark hinged door against its cabinet frame. Prefer the image with a smaller door opening "
        "and the door more nearly flush with the cabinet. Judge the door angle, not gripper position."
    ),
    "button-press": (
        "Press the red circular button fully into the yellow box. Rank primarily by the length of the exposed "
        "dark gray shaft between the red button cap and the yellow box: a shorter exposed shaft means the "
        "button is farther pressed and is always better; a red cap flush against the yellow face is best. "
        "Ignore fingertip position whenever shaft lengths differ. Only when shaft lengths are visually tied, "
        "prefer the white-and-cyan fingertips closer to, aligned with, and pushing the red cap."
    ),
}

PAPER_GOAL_PROMPT = (
    "The goal is to {task_description}. Rank the images from best to worst by how well they achieve the goal. "
    "You must choose a complete best-to-worst ranking even if differences are subtle."
)

PAPER_RLVLMF_ANALYSIS_PROMPT = (
    "Consider the following two robot end-effector observations.\n\n"
    "{image_1}\n\n"
    "{image_2}\n\n"
    "1. Describe what is happening in Image 1.\n"
    "2. Describe what is happening in Image 2.\n"
    "3. The goal is to {task_description}. Is there a difference between them in terms of how well the goal "
    "is being achieved?"
)

PAPER_RLVLMF_SELECTION_PROMPT = (
    "Based on the text below answering the questions:\n\n"
    "{stage_1_response}\n\n"
    "Is the goal better achieved by Image 1 or Image 2, all things considered?\n"
    "Reply with a single line containing only 0 if Image 1 is better, or 1 if Image 2 is better. "
    "Reply -1 if you are unsure or there is no meaningful difference."
)

# Not from the paper: appended only when structured output is off or the server rejected it,
# so that a free-text answer ends in a line the parser can read.
DEFAULT_FORMAT_INSTRUCTION = (
    "End your reply with one line of the form 'Ranking: a > b > ...' that lists all {k} image numbers "
    "(1 to {k}) exactly once, from best to worst."
)

# Extra descriptions (not from the paper) for tasks whose name alone reads poorly.
EXTRA_TASK_DESCRIPTIONS: dict[str, str] = {
    "cartpole": (
        "keep the pole balanced upright on the cart; prefer the image in which the pole is closer to vertical "
        "and the cart is nearer the centre of the track"
    ),
}

_VERBS = {
    "open": "open",
    "close": "close",
    "press": "press",
    "push": "push",
    "pull": "pull",
    "pick": "pick up",
    "place": "place",
    "insert": "insert",
    "slide": "slide",
    "turn": "turn",
    "unplug": "unplug",
    "lock": "lock",
    "unlock": "unlock",
    "sweep": "sweep",
    "reach": "reach",
    "hammer": "hammer",
    "dial": "turn",
    "assembly": "assemble",
    "disassemble": "disassemble",
    "retrieve": "retrieve",
    "remove": "remove",
    "rotate": "rotate",
    "hang": "hang",
    "put": "put",
}
_MODIFIERS = {
    "topdown": "from the top down",
    "wall": "with a wall in the way",
    "side": "from the side",
    "back": "backwards",
    "into": "into the goal",
    "out": "out",
    "goal": "to the goal",
    "under": "under",
    "on": "on",
    "off": "off",
}


def derive_description(task: str) -> str:
    """A readable task description from a Meta-World style name.

    ``button-press-topdown-wall-v3`` -> "press the button from the top down with a wall in the way;
    prefer the image that shows more progress toward completing this".
    """
    name = short_name(task)
    if name in EXTRA_TASK_DESCRIPTIONS:
        return EXTRA_TASK_DESCRIPTIONS[name]
    words = [w for w in name.replace("_", "-").split("-") if w]
    verb_at = next((i for i, w in enumerate(words) if w in _VERBS), None)
    if verb_at is None:
        action = "complete the '" + " ".join(words) + "' task"
    else:
        objects = [w for w in words[:verb_at] if w not in _MODIFIERS]
        rest = words[verb_at + 1 :]
        extra_verbs = [_VERBS[w] for w in rest if w in _VERBS]
        modifiers = [_MODIFIERS.get(w, w) for w in rest if w not in _VERBS]
        action = _VERBS[words[verb_at]]
        if extra_verbs:
            action += " and " + " and ".join(extra_verbs)
        action += " the " + (" ".join(objects) if objects else "object")
        if modifiers:
            action += " " + " ".join(modifiers)
    return action + "; prefer the image that shows more progress toward completing this"


def goal_clause(description: str) -> str:
    """Fit a description into "The goal is to {description}.": lower-case its first letter, drop a final period."""
    text = description.strip()
    if text.endswith("."):
        text = text[:-1]
    if text[:1].isupper() and not text[1:2].isupper():
        text = text[0].lower() + text[1:]
    return text


@dataclass(frozen=True)
class PromptSet:
    """All prompt texts of a teacher; :meth:`description` resolves a task's description."""

    goal_prompt: str = PAPER_GOAL_PROMPT
    format_instruction: str = DEFAULT_FORMAT_INSTRUCTION
    rlvlmf_analysis_prompt: str = PAPER_RLVLMF_ANALYSIS_PROMPT
    rlvlmf_selection_prompt: str = PAPER_RLVLMF_SELECTION_PROMPT
    tasks: Mapping[str, str] = field(default_factory=lambda: dict(PAPER_TASK_DESCRIPTIONS))

    def description(self, task: str) -> str:
        """The task description in the form that follows "The goal is to"."""
        name = short_name(task)
        text = self.tasks.get(name) or self.tasks.get(task) or derive_description(name)
        return goal_clause(text)

    def rank_prompt(self, task: str) -> str:
        return self.goal_prompt.replace("{task_description}", self.description(task))

    def format_text(self, k: int) -> str:
        return self.format_instruction.replace("{k}", str(k))

    def analysis_parts(self, task: str) -> tuple[str, str, str]:
        """The RL-VLM-F analysis prompt split around its two images: (before 1, between, after 2)."""
        marker = "\x00IMG\x00"
        text = (
            self.rlvlmf_analysis_prompt.replace("{task_description}", self.description(task))
            .replace("{image_1}", marker)
            .replace("{image_2}", marker)
        )
        before, between, after = text.split(marker)
        return before.rstrip(), between.strip(), after.lstrip()

    def selection_prompt(self, stage_1_response: str) -> str:
        return self.rlvlmf_selection_prompt.replace("{stage_1_response}", stage_1_response)

    def to_dict(self) -> dict[str, Any]:
        return {
            "goal_prompt": self.goal_prompt,
            "format_instruction": self.format_instruction,
            "rlvlmf_analysis_prompt": self.rlvlmf_analysis_prompt,
            "rlvlmf_selection_prompt": self.rlvlmf_selection_prompt,
            "tasks": dict(self.tasks),
        }


_KEYS = ("goal_prompt", "format_instruction", "rlvlmf_analysis_prompt", "rlvlmf_selection_prompt", "tasks")
_PLACEHOLDERS = {
    "goal_prompt": ("{task_description}",),
    "format_instruction": (),
    "rlvlmf_analysis_prompt": ("{image_1}", "{image_2}", "{task_description}"),
    "rlvlmf_selection_prompt": ("{stage_1_response}",),
}


def _read_file(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise ConfigError("teacher.prompts_file", str(path), "an existing YAML or JSON file")
    text = p.read_text()
    import yaml

    try:
        data = json.loads(text) if p.suffix.lower() == ".json" else yaml.safe_load(text)
    except (ValueError, yaml.YAMLError) as err:
        kind = "JSON" if p.suffix.lower() == ".json" else "YAML"
        raise ConfigError("teacher.prompts_file", str(path), f"valid {kind} ({parse_error_line(err)})") from None
    if not isinstance(data, dict):
        raise ConfigError("teacher.prompts_file", str(path), f"a mapping with keys among {list(_KEYS)}")
    return data


def load_prompts(
    prompts_file: Optional[str | Path] = None,
    task: Optional[str] = None,
    task_description: Optional[str] = None,
) -> PromptSet:
    """The paper's prompts, updated from ``prompts_file``, then ``task_description`` for ``task``.

    Args:
        prompts_file: a YAML or JSON file overriding the paper's prompts (``teacher.prompts_file``).
        task: the task ``task_description`` describes.
        task_description: replaces the description of ``task``.
    """
    prompts = PromptSet()
    if prompts_file is not None:
        data = _read_file(prompts_file)
        unknown = sorted(set(data) - set(_KEYS))
        if unknown:
            raise ConfigError(f"teacher.prompts_file[{unknown[0]}]", data[unknown[0]], f"one of the keys {list(_KEYS)}")
        updates: dict[str, Any] = {}
        for key in _KEYS[:-1]:
            if key in data:
                value = data[key]
                missing = [ph for ph in _PLACEHOLDERS[key] if not isinstance(value, str) or ph not in value]
                if key == "rlvlmf_analysis_prompt" and isinstance(value, str):
                    missing += [ph for ph in ("{image_1}", "{image_2}") if value.count(ph) > 1]
                if not isinstance(value, str) or missing:
                    raise ConfigError(
                        f"teacher.prompts_file[{key}]",
                        value,
                        f"a string containing {list(_PLACEHOLDERS[key])} (each image placeholder once)",
                    )
                updates[key] = value
        tasks = dict(prompts.tasks)
        user_tasks = data.get("tasks") or {}
        if not isinstance(user_tasks, dict) or not all(isinstance(v, str) for v in user_tasks.values()):
            raise ConfigError("teacher.prompts_file[tasks]", user_tasks, "a mapping of task name -> description")
        tasks.update({short_name(name): text for name, text in user_tasks.items()})
        prompts = replace(prompts, tasks=tasks, **updates)
    if task_description is not None:
        if task is None:
            raise ValueError("task_description needs the task it describes")
        prompts = replace(prompts, tasks={**prompts.tasks, short_name(task): task_description})
    return prompts
