"""HOI4D's category and task tables (facts from the HOI4D toolkit's ``definitions/``), as sentences.

``C*`` is the object category, ``T*`` the task within it. The sentences are written for this
library from ``definitions/task/task_definitions.csv`` (same meaning, the object named).
"""

from __future__ import annotations

CATEGORIES: dict[int, str] = {
    1: "toy car", 2: "mug", 3: "laptop", 4: "storage furniture", 5: "bottle", 6: "safe", 7: "bowl",
    8: "bucket", 9: "scissors", 11: "pliers", 12: "kettle", 13: "knife", 14: "trash can", 17: "lamp",
    18: "stapler", 20: "chair",
}
"""Category id -> object name (ids 10, 15, 16 and 19 are unused by HOI4D)."""

TASKS: dict[int, dict[int, str]] = {
    1: {1: "pick up the toy car and place it", 2: "push the toy car", 3: "put the toy car in the drawer",
        4: "take the toy car out of the drawer"},
    2: {1: "pick up the mug and place it", 2: "put the mug in the drawer", 3: "take the mug out of the drawer",
        4: "fill the mug with water from a kettle", 5: "pour the water from the mug into another mug",
        6: "pick up the mug of water and place it"},
    3: {1: "pick up the laptop and place it", 2: "open and close the laptop's display"},
    4: {1: "open and close the drawer", 2: "open and close the cabinet door", 3: "put the drink in the cabinet door",
        4: "put the drink in the drawer"},
    5: {1: "pick up the bottle and place it", 2: "pour all the water from the bottle into a mug",
        3: "put the bottle in the drawer", 4: "take the bottle out of the drawer", 5: "reposition the bottle",
        6: "pick up the bottle of water and place it"},
    6: {1: "open and close the door of the safe", 2: "put something in the safe",
        3: "take something out of the safe"},
    7: {1: "pick up the bowl and place it", 2: "put the bowl in the drawer", 3: "take the bowl out of the drawer",
        4: "take the ball out of the bowl", 5: "put the ball in the bowl",
        6: "pick up the bowl with the ball and place it"},
    8: {1: "pick up the bucket and place it", 2: "pour the water from the bucket into another bucket"},
    9: {1: "pick up the scissors and place them", 2: "cut something with the scissors"},
    11: {1: "pick up the pliers and place them", 2: "take the pliers out of the drawer",
         3: "put the pliers in the drawer", 4: "clamp something with the pliers"},
    12: {1: "pick up the kettle and place it", 2: "pour water from the kettle into a mug"},
    13: {1: "pick up the knife and place it", 2: "take the knife out of the drawer", 3: "put the knife in the drawer",
         4: "cut the apple with the knife"},
    14: {1: "open and close the trash can", 2: "throw something into the trash can"},
    17: {1: "pick up the lamp and place it", 2: "turn and fold the lamp", 3: "turn the lamp on and off"},
    18: {1: "pick up the stapler and place it", 2: "bind the paper with the stapler"},
    20: {1: "pick up the chair and put it back where it was", 2: "pick up the chair and put it back where it was",
         3: "move the chair to a new position", 4: "move the chair to a new position"},
}
"""Category id -> task id -> instruction."""

LEFT_HAND_LABEL: dict[int, int] = {8: 6, 17: 6, 20: 3}
"""2D motion-segmentation label of the left hand, for the categories that annotate it (label 2 is
always the right hand; ``definitions/motion segmentation/label.csv``)."""

RIGHT_HAND_LABEL = 2


def palette_colour(label: int) -> tuple[int, int, int]:
    """RGB colour of a segmentation label in HOI4D's (PASCAL VOC style) palette."""
    r = g = b = 0
    c = label
    for j in range(8):
        r |= ((c >> 0) & 1) << (7 - j)
        g |= ((c >> 1) & 1) << (7 - j)
        b |= ((c >> 2) & 1) << (7 - j)
        c >>= 3
    return r, g, b


def task_sentence(category: int, task: int) -> str | None:
    """The instruction of (C, T), or None when HOI4D defines no such task."""
    return TASKS.get(category, {}).get(task)
