#!/usr/bin/env python
"""How the tiny UniDex-VLA prompt tokenizer (``unidex_policies/unidex_vla/assets/tiny_tokenizer.model``) was made.

A 1024-piece sentencepiece BPE model for the file-free ``tiny`` and ``small`` presets (``image_token_id`` 1024,
``vocab_size`` 1025), trained on a generated corpus of English manipulation prompts ("Use <Hand> hands to
<verb> the <object>." over the eight hands and the H2O / HOI4D / TACO / HOT3D action vocabulary) plus common
English sentences. Special ids as in Gemma: pad 0, eos 1, bos 2, unk 3; Gemma-like text handling (identity
normalisation, no dummy prefix, extra whitespace kept, digits split, byte fallback, ``"\\n"`` one piece), so
every string round-trips. The corpus and the training are deterministic (fixed seed, one thread): running
this script again reproduces the committed file byte for byte. Usage::

    python tools/train_tiny_tokenizer.py            # rewrites the shipped model
    python tools/train_tiny_tokenizer.py --out X.model --corpus-out corpus.txt
"""

from __future__ import annotations

import argparse
import io
import random
import sys
from pathlib import Path

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "unidex_policies" / "unidex_vla" / "assets" / "tiny_tokenizer.model"
VOCAB_SIZE = 1024

HANDS = ["Inspire", "Leap", "Shadow", "Allegro", "Ability", "Oymotion", "Xhand", "Wuji"]

VERBS = [
    # H2O
    "grab", "place", "open", "close", "pour", "take out", "put in", "apply", "read", "squeeze", "spray",
    # HOI4D
    "pick up", "put down", "push", "pull", "carry", "dump", "reach out to", "cut", "stack", "rotate",
    "open the lid of", "close the lid of", "pick up and put down", "throw away",
    # TACO
    "stir", "scoop", "brush", "dust", "smear", "scrape", "skim", "wipe", "hammer", "measure", "sweep",
    "stab", "poke", "flip", "press", "spread", "sprinkle", "knock", "tap",
    # HOT3D and general
    "hold", "lift", "lower", "move", "slide", "turn", "twist", "shake", "drop", "hand over", "insert",
    "remove", "unscrew", "screw", "fold", "unfold", "grasp", "release", "touch", "point at", "inspect",
    "clean", "fill", "empty", "plug in", "unplug", "switch on", "switch off", "pinch", "tilt", "wave",
]

OBJECTS = [
    # H2O
    "book", "espresso", "lotion", "spray", "milk", "cocoa", "chips", "cappuccino",
    # HOI4D
    "toy car", "mug", "laptop", "drawer", "bottle", "safe", "bowl", "bucket", "scissors", "pliers", "kettle",
    "knife", "trash can", "lamp", "stapler", "chair", "cabinet door",
    # TACO
    "brush", "spoon", "spatula", "fork", "plate", "cup", "pan", "teapot", "roller", "glue gun", "ruler",
    "screwdriver", "wrench", "hammer", "sponge", "cloth", "box", "tray", "pot", "bowl of water", "cutting board",
    # HOT3D
    "ketchup", "mustard", "mayonnaise", "keyboard", "mouse", "white mug", "black mug", "dino toy", "can",
    "cereal box", "potato", "banana", "apple", "orange", "birdhouse", "vase", "flask", "whiteboard marker",
    "holder", "dumbbell", "bread", "cheese", "jar", "lid", "remote", "phone", "pen", "pencil", "tape",
    "cube", "ball", "block", "towel", "bag", "shoe", "key", "door handle", "faucet", "switch", "button",
]

ADJECTIVES = ["red", "blue", "green", "yellow", "black", "white", "small", "large", "empty", "full", "wooden",
              "metal", "plastic", "glass", "left", "right", "near", "far", "top", "bottom", "soft", "heavy"]
PLACES = ["table", "shelf", "box", "plate", "tray", "sink", "counter", "drawer", "basket", "bowl", "floor",
          "cabinet", "stove", "desk", "bin", "corner"]
PREPS = ["on", "in", "into", "onto", "next to", "behind", "in front of", "under", "above", "near"]
SIDES = ["left", "right", "both"]

COMMON = (
    "the a an and or but if then when while with without from to of in on at by for as is are was were be "
    "been has have had do does did will would can could should may might must this that these those it its "
    "they them their we our you your he she his her I me my not no yes all any some each every more most "
    "other such only own same so than too very just now here there where what which who how why up down out "
    "over under again first last next new old good bad big little long short high low hand hands finger "
    "fingers thumb index middle ring pinky palm wrist arm robot gripper object objects task step steps slowly "
    "quickly carefully gently firmly then after before until one two three four five six seven eight nine "
    "ten time move moving picked placed opened closed poured held lifted pushed pulled turned rotated "
    "water coffee tea food kitchen room home scene camera view point cloud position left right front back "
    "side top bottom inside outside around through across along between together away toward"
).split()


def corpus(n_lines: int = 20000, seed: int = 0) -> list[str]:
    """The deterministic training corpus (one prompt per line)."""
    rng = random.Random(seed)
    lines = []
    for hand in HANDS:  # every hand x verb x object pair at least once in the canonical template
        for verb in VERBS:
            lines.append(f"Use {hand} hands to {verb} the {rng.choice(OBJECTS)}.")
        for obj in OBJECTS:
            lines.append(f"Use {hand} hands to {rng.choice(VERBS)} the {obj}.")
    templates = [
        "Use {H} hands to {V} the {O}.",
        "Use {H} hands to {V} the {A} {O}.",
        "Use the {S} {H} hand to {V} the {O}.",
        "Use {H} hands to {V} the {O} {P} the {L}.",
        "{H} hand: {V} the {O}.",
        "{Vc} the {O} with the {S} hand.",
        "{Vc} the {A} {O} {P} the {L}, then {V} the {O2}.",
        "Use {H} hands to {V} the {O} and {V2} the {O2}.",
        "{Vc} the {O} {N} times.",
        "Move the {O} {N} cm to the {S}.",
    ]
    while len(lines) < n_lines:
        v = rng.choice(VERBS)
        lines.append(rng.choice(templates).format(
            H=rng.choice(HANDS), V=v, Vc=v[0].upper() + v[1:], V2=rng.choice(VERBS), O=rng.choice(OBJECTS),
            O2=rng.choice(OBJECTS), A=rng.choice(ADJECTIVES), P=rng.choice(PREPS), L=rng.choice(PLACES),
            S=rng.choice(SIDES), N=rng.randint(0, 100)))
        if len(lines) % 4 == 0:  # plain English
            words = rng.choices(COMMON, k=rng.randint(4, 14))
            lines.append(" ".join(words).capitalize() + rng.choice([".", ".", "?", "!", ","]))
    return lines


def train(out: Path, corpus_out: Path | None = None) -> Path:
    import sentencepiece as spm

    lines = corpus()
    if corpus_out is not None:
        corpus_out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    model = io.BytesIO()
    spm.SentencePieceTrainer.train(
        sentence_iterator=iter(lines), model_writer=model, model_type="bpe", vocab_size=VOCAB_SIZE,
        pad_id=0, eos_id=1, bos_id=2, unk_id=3, pad_piece="<pad>", eos_piece="<eos>", bos_piece="<bos>",
        unk_piece="<unk>", user_defined_symbols=["\n"], byte_fallback=True, split_digits=True,
        normalization_rule_name="identity", add_dummy_prefix=False, remove_extra_whitespaces=False,
        allow_whitespace_only_pieces=True, character_coverage=1.0, num_threads=1, input_sentence_size=0,
        shuffle_input_sentence=False, minloglevel=2,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(model.getvalue())
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--corpus-out", type=Path, default=None, help="also write the corpus text here")
    args = ap.parse_args(argv)
    path = train(args.out, args.corpus_out)
    print(f"wrote {path} ({path.stat().st_size} bytes, {VOCAB_SIZE} pieces)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
