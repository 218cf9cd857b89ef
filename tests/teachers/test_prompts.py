"""Prompts: the paper's appendix texts by default, derived descriptions, and user overrides."""

import json

import pytest

from rankrl.errors import ConfigError
from rankrl.teachers.prompts import PromptSet, derive_description, goal_clause, load_prompts

# The appendix of the paper, word for word (sections "Task Prompts", "Goal Prompt", "RL-VLM-F Prompt").
PAPER_DRAWER = "Open the drawer by pulling it outward; prefer the image in which the drawer is visibly farther open."
PAPER_GOAL_TAIL = (
    "Rank the images from best to worst by how well they achieve the goal. "
    "You must choose a complete best-to-worst ranking even if differences are subtle."
)
PAPER_SELECTION_LINES = [
    "Based on the text below answering the questions:",
    "Is the goal better achieved by Image 1 or Image 2, all things considered?",
    "Reply with a single line containing only 0 if Image 1 is better, or 1 if Image 2 is better. "
    "Reply -1 if you are unsure or there is no meaningful difference.",
]


def test_default_rank_prompt_is_the_papers_goal_prompt():
    prompts = PromptSet()
    assert prompts.tasks["drawer-open"] == PAPER_DRAWER
    expected = (
        "The goal is to open the drawer by pulling it outward; prefer the image in which the drawer is "
        "visibly farther open. " + PAPER_GOAL_TAIL
    )
    assert prompts.rank_prompt("drawer-open-v3") == expected
    assert prompts.tasks["door-close"].endswith("Judge the door angle, not gripper position.")
    assert prompts.tasks["button-press"].startswith("Press the red circular button fully into the yellow box.")


def test_default_rlvlmf_prompts_are_the_papers():
    prompts = PromptSet()
    before, between, after = prompts.analysis_parts("door-close")
    assert before == "Consider the following two robot end-effector observations."
    assert between == ""
    assert after.startswith("1. Describe what is happening in Image 1.\n2. Describe what is happening in Image 2.\n")
    assert "3. The goal is to close the dark hinged door against its cabinet frame." in after
    assert after.endswith("Is there a difference between them in terms of how well the goal is being achieved?")
    selection = prompts.selection_prompt("STAGE ONE TEXT")
    assert "\n\nSTAGE ONE TEXT\n\n" in selection
    for line in PAPER_SELECTION_LINES:
        assert line in selection


def test_goal_clause_fits_the_sentence():
    assert goal_clause("Open the drawer.") == "open the drawer"
    assert goal_clause("USB plug in") == "USB plug in"


@pytest.mark.parametrize(
    "task,starts",
    [
        ("button-press-topdown-wall-v3", "press the button from the top down with a wall in the way"),
        ("peg-insert-side-v3", "insert the peg from the side"),
        ("window-close", "close the window"),
        ("pick-place-v3", "pick up and place the object"),
    ],
)
def test_derived_descriptions_read_as_sentences(task, starts):
    text = derive_description(task)
    assert text.startswith(starts)
    assert PromptSet().rank_prompt(task).startswith("The goal is to " + starts)


def test_unknown_words_still_give_a_description():
    assert "coffee button" in derive_description("coffee-button-v3")


def test_overrides_from_yaml_and_json(tmp_path):
    yaml_file = tmp_path / "p.yaml"
    yaml_file.write_text(
        "goal_prompt: 'Goal: {task_description}. Rank them.'\n"
        "tasks:\n  drawer-open-v3: 'pull the drawer all the way'\n  reach: 'touch the red dot'\n"
    )
    prompts = load_prompts(yaml_file)
    assert prompts.rank_prompt("drawer-open") == "Goal: pull the drawer all the way. Rank them."
    assert prompts.rank_prompt("reach-v3") == "Goal: touch the red dot. Rank them."
    assert prompts.rlvlmf_selection_prompt == PromptSet().rlvlmf_selection_prompt

    json_file = tmp_path / "p.json"
    json_file.write_text(json.dumps({"rlvlmf_selection_prompt": "Analysis: {stage_1_response}\nAnswer 0, 1 or -1."}))
    assert load_prompts(json_file).selection_prompt("xyz") == "Analysis: xyz\nAnswer 0, 1 or -1."


def test_task_description_overrides_the_file(tmp_path):
    prompts = load_prompts(None, "door-close-v3", "Shut the door.")
    assert prompts.rank_prompt("door-close") == "The goal is to shut the door. " + PAPER_GOAL_TAIL
    assert prompts.rank_prompt("drawer-open").startswith("The goal is to open the drawer by pulling")


@pytest.mark.parametrize(
    "content,field",
    [
        ("colour: red\n", "colour"),
        ("goal_prompt: 'Rank the images.'\n", "goal_prompt"),
        ("rlvlmf_analysis_prompt: 'Look at {image_1}.'\n", "rlvlmf_analysis_prompt"),
        (
            "rlvlmf_analysis_prompt: '{image_1} {image_2} {image_1} {task_description}'\n",
            "rlvlmf_analysis_prompt",
        ),
        ("tasks: [a, b]\n", "tasks"),
    ],
)
def test_bad_prompt_files_are_rejected(tmp_path, content, field):
    f = tmp_path / "bad.yaml"
    f.write_text(content)
    with pytest.raises(ConfigError, match=field):
        load_prompts(f)


def test_missing_prompt_file_is_rejected(tmp_path):
    with pytest.raises(ConfigError, match="prompts_file"):
        load_prompts(tmp_path / "nope.yaml")
