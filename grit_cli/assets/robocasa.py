"""RoboCasa's Objaverse object categories and their mapping into the paper's three categories.

Source: RoboCasa's object registry, `OBJ_CATEGORIES` in robocasa/models/objects/kitchen_objects.py
(each category's `types`), and the Objaverse instance counts of its docs (objects.md). Only the
categories with Objaverse instances are listed. The paper (Sec. V-C) regroups RoboCasa's labels
into fruit_vegetable, household_utensil_tool and packed_goods & drink & bread_food; by RoboCasa's
types that is:

    fruit_vegetable           <- fruit, vegetable
    household_utensil_tool    <- utensil, tool
    packed_goods_drink_bread  <- packaged_food, drink, bread_food

Everything else (receptacles, cleaners, sweets, dairy, meat, ...) is not in the evaluation set.
By the registry's counts this mapping admits 237 / 99 / 249 objects; the paper reports 135 / 82
/ 156 after a filtering step it does not describe, so the downloaded set is a superset.
RoboCasa's code does not list Objaverse uids, so the uid list comes from the user (see
`read_registry` in download.py).
"""

from __future__ import annotations

PAPER_CATEGORIES = {
    "fruit_vegetable": ("fruit", "vegetable"),
    "household_utensil_tool": ("utensil", "tool"),
    "packed_goods_drink_bread": ("packaged_food", "drink", "bread_food"),
}

# category: (RoboCasa types, Objaverse instances in RoboCasa)
ROBOCASA_OBJAVERSE: dict[str, tuple[tuple[str, ...], int]] = {
    "liquor": (("drink", "alcohol"), 12),
    "apple": (("fruit",), 22),
    "avocado": (("vegetable",), 7),
    "bagel": (("bread_food",), 9),
    "bagged_food": (("packaged_food",), 9),
    "baguette": (("bread_food",), 6),
    "banana": (("fruit",), 23),
    "bar": (("packaged_food",), 10),
    "bar_soap": (("cleaner",), 4),
    "beer": (("drink", "alcohol"), 17),
    "bell_pepper": (("vegetable",), 4),
    "bottled_drink": (("drink",), 5),
    "bottled_water": (("drink",), 14),
    "bowl": (("receptacle", "stackable"), 20),
    "boxed_drink": (("drink",), 7),
    "boxed_food": (("packaged_food",), 10),
    "bread": (("bread_food",), 20),
    "broccoli": (("vegetable",), 3),
    "cake": (("sweets",), 10),
    "can": (("drink",), 14),
    "candle": (("decoration",), 15),
    "canned_food": (("packaged_food",), 16),
    "carrot": (("vegetable",), 7),
    "cereal": (("packaged_food",), 14),
    "cheese": (("dairy",), 9),
    "chips": (("packaged_food",), 16),
    "chocolate": (("sweets",), 15),
    "coffee_cup": (("drink",), 18),
    "condiment_bottle": (("condiment",), 3),
    "corn": (("vegetable",), 4),
    "croissant": (("pastry",), 10),
    "cucumber": (("vegetable",), 6),
    "cup": (("receptacle", "stackable"), 4),
    "cupcake": (("sweets",), 16),
    "cutting_board": (("receptacle",), 12),
    "donut": (("sweets", "pastry"), 16),
    "egg": (("dairy",), 13),
    "eggplant": (("vegetable",), 5),
    "fish": (("meat",), 12),
    "fork": (("utensil",), 12),
    "garlic": (("vegetable",), 5),
    "hot_dog": (("cooked_food",), 7),
    "jam": (("packaged_food",), 7),
    "jug": (("receptacle",), 9),
    "ketchup": (("condiment",), 10),
    "kettle_electric": (("receptacle",), 9),
    "kettle_non_electric": (("receptacle",), 18),
    "kiwi": (("fruit",), 7),
    "knife": (("utensil",), 27),
    "ladle": (("utensil",), 5),
    "lemon": (("vegetable",), 18),
    "lime": (("vegetable",), 4),
    "mango": (("fruit",), 15),
    "milk": (("dairy", "drink"), 8),
    "mug": (("receptacle", "stackable"), 18),
    "mushroom": (("vegetable",), 16),
    "onion": (("vegetable",), 10),
    "orange": (("fruit",), 12),
    "pan": (("receptacle",), 20),
    "pot": (("receptacle",), 3),
    "peach": (("fruit",), 7),
    "pear": (("fruit",), 16),
    "plate": (("receptacle",), 18),
    "potato": (("vegetable",), 19),
    "rolling_pin": (("tool",), 6),
    "scissors": (("tool",), 11),
    "shaker": (("condiment",), 4),
    "soap_dispenser": (("cleaner",), 6),
    "spatula": (("utensil",), 14),
    "sponge": (("cleaner",), 8),
    "spoon": (("utensil",), 24),
    "spray": (("cleaner",), 3),
    "squash": (("vegetable",), 9),
    "steak": (("meat",), 11),
    "sweet_potato": (("vegetable",), 3),
    "tangerine": (("fruit",), 7),
    "teapot": (("receptacle",), 11),
    "tomato": (("vegetable",), 8),
    "tray": (("receptacle",), 11),
    "waffle": (("sweets",), 4),
    "water_bottle": (("drink",), 22),
    "wine": (("drink", "alcohol"), 12),
    "yogurt": (("dairy", "packaged_food"), 3),
}


def paper_category(robocasa_category: str) -> str | None:
    """The paper's category of a RoboCasa category, or None when it is not in the evaluation set."""
    entry = ROBOCASA_OBJAVERSE.get(robocasa_category)
    if entry is None:
        return None
    for paper, types in PAPER_CATEGORIES.items():
        if set(entry[0]) & set(types):
            return paper
    return None


def expected_counts() -> dict[str, int]:
    """Objects per paper category that RoboCasa's registry admits under the mapping."""
    out = dict.fromkeys(PAPER_CATEGORIES, 0)
    for cat, (_, n) in ROBOCASA_OBJAVERSE.items():
        if (p := paper_category(cat)) is not None:
            out[p] += n
    return out
