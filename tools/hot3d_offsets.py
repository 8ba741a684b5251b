"""Refit and check the hands' ``hot3d`` dummy-base offsets on the real HOT3D sample, with a held-out split.

For every hand and side (the HOT3D sample: Aria P0003, the reader's default RGB stream, 34 frames):

1. the official UniDex offset (the ``base_joint`` origin of ``urdf/hot3d/<Hand>/<side>/main.urdf`` in the
   reference release, i.e. what the hands shipped before the refit) and the shipped one (``hand.toml``);
2. a fit with the project's calibration (:func:`unidex_core.retarget.calibrate_offset`, what
   ``unidex retarget --calibrate`` runs; start and prior centre the official offset) on the FIT frames only,
   under the refit rule (:data:`RULES`; ``map``, no axis held, is what the hands ship; ``--compare-rules``
   compares the rules on the held-out frames);
3. the mean fingertip residual through convert's path (:func:`unidex_core.pipeline.episode.retarget_clip`, the
   whole clip retargeted, the residual averaged over the HELD-OUT frames and over all frames) with the official,
   the refit and the shipped offsets;
4. auto-calibration on the whole sample started from the shipped offset (the move and its 1-sigma).

The split is contiguous: FIT = the first half of the frames, HELD-OUT = the second half. Adjacent frames
at 30 fps are near copies of each other, so every other frame would hold out poses the fit has already seen;
the second half holds out later poses of the motion.

Usage::

    .venv/bin/python tools/hot3d_offsets.py [--root ../shared/reference/hot3d-sample] [--hands ability,...]
        [--json out.json] [--markdown] [--rule map|hold-all|hold-one] [--compare-rules]

Prints one row per hand and side (and the Markdown table of docs/retargeting.md with ``--markdown``).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np

HANDS = ["ability", "allegro", "inspire", "leap", "oymotion", "shadow", "wuji", "xhand"]
SIDES = ("left", "right")
REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO.parent / "shared" / "reference" / "hot3d-sample"
OFFICIAL = REPO.parent / "shared" / "reference" / "unidex-official"
TARGET_MM = 10.0
REFIT_ABOVE_MM = 9.0
"""A side is refit where the official offset's residual exceeds this: the bound, less 1 mm of margin (Shadow left
sits at 9.98 mm with the official offset, where any change of the solver could cross 10 mm)."""
AXES = ("x", "y", "z", "roll", "pitch", "yaw")


def hand_registry(hands):
    """A registry with ``hands``: the installed plugins, else this repository's hand manifests."""
    from unidex_core import registry as reg_mod

    reg = reg_mod.build_registry(discover=True)
    missing = [h for h in hands if h not in reg.hands.names()]
    if missing:  # not installed (a bare checkout): the first-party hand manifests of this repository
        reg = reg_mod.build_registry(discover=True, extra_plugins=[
            (f"repo-{h}", reg_mod.HandManifest(f"unidex_hands.{h}:hand.toml", f"repo-{h}")) for h in missing])
    return reg


def load_sample(root: Path = SAMPLE):
    """``(clip, frames)`` of the HOT3D sample (one sequence, one clip, default stream)."""
    from unidex_sources.hot3d.reader import Hot3DReader

    (seq,) = Hot3DReader().sequences(root)
    (clip,) = Hot3DReader().clips(seq)
    return clip, list(clip.frames())


@contextmanager
def sample_with_hands(hands, root: Path = SAMPLE):
    """``(registry, clip, frames)``: the sample at ``root`` read with :func:`hand_registry` of ``hands`` as the
    process registry, the previous registry back afterwards."""
    from unidex_core import registry as reg_mod

    reg = hand_registry(hands)
    prev = reg_mod.set_registry(reg)
    try:
        clip, frames = load_sample(root)
        yield reg, clip, frames
    finally:
        reg_mod.set_registry(prev)


def split(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(fit, held_out)`` frame indices: the first half and the second half."""
    idx = np.arange(n)
    return idx[: n // 2], idx[n // 2:]


def official_offset(hand: str, side: str, root: Path = OFFICIAL):
    """The official UniDex ``hot3d`` base-joint origin of (hand, side), read from the reference URDF."""
    from unidex_core.specs import Offset

    name = hand.capitalize()
    base = json.loads((root / "urdf" / "base" / name / "config.json").read_text())["base_joint"]
    text = (root / "urdf" / "hot3d" / name / side / "main.urdf").read_text()
    m = re.search(rf'<joint name="{re.escape(base)}".*?(<origin[^>]*>)', text, re.S)
    xyz = m and re.search(r'xyz="([^"]+)"', m.group(1))
    rpy = m and re.search(r'rpy="([^"]+)"', m.group(1))
    if not (xyz and rpy):
        raise ValueError(f"{root}/urdf/hot3d/{name}/{side}/main.urdf: no origin xyz/rpy for joint {base}")
    return Offset.from_vector([float(v) for v in (xyz.group(1) + " " + rpy.group(1)).split()])


def residuals(clip, frames, spec, side: str, offset) -> np.ndarray:
    """``(T,)`` mean fingertip residual (mm) per frame through convert's path with ``offset`` on ``side``."""
    from unidex_core.pipeline.episode import SIDES as EP_SIDES
    from unidex_core.pipeline.episode import retarget_clip

    rc = retarget_clip(clip, spec, offsets={side: offset}, source="hot3d", frames=frames)
    res = rc.frames["retarget.residual_mm"].astype(float).reshape(len(frames), 2, 5)
    return np.nanmean(res[:, EP_SIDES.index(side)], axis=1)


def side_arrays(frames, side: str):
    from unidex_core.pipeline.episode import _hand_arrays

    tips, T, valid = _hand_arrays(frames, side)
    return np.where(valid[:, None, None], tips, np.nan), T


HOLD_SIGMA = 1e-6
"""Prior sigma (m or rad) that holds an axis at the prior's centre."""


def calibrate(spec, side: str, frames, idx, initial, hold=()):
    """The project's calibration (as ``unidex retarget --calibrate``) on ``frames[idx]``; axes named in ``hold``
    (``x y z roll pitch yaw``) are held at ``initial`` (a prior of :data:`HOLD_SIGMA`), the rest get the default
    prior."""
    from unidex_core.retarget import RetargetConfig, calibrate_offset
    from unidex_core.retarget.calibrate import DEFAULT_PRIOR_SIGMA, prior_vector

    tips, T = side_arrays(frames, side)
    rt = RetargetConfig(hand=spec, side=side, source="hot3d", offset=initial).build()
    sig = prior_vector(DEFAULT_PRIOR_SIGMA)
    sig[[AXES.index(a) for a in hold]] = HOLD_SIGMA
    return calibrate_offset(rt, tips[idx], T[idx], initial=initial, prior_sigma=tuple(sig))


def undetermined(c, hold=()) -> list[str]:
    return [a for a, d in zip(AXES, c.determined, strict=True) if not d and a not in hold]


RULES = ("map", "hold-all", "hold-one")
"""How a refit treats the axes the fit frames leave undetermined (posterior 1-sigma above half the prior's):

* ``map`` (the rule the shipped offsets follow): none is held. The fit is the calibration's MAP estimate with its
  default prior centred on the official offset, exactly ``unidex retarget --calibrate --offset <official>`` on the
  fit frames: the prior, not a hold, keeps what the data leave free near the official value, and the undetermined
  axes are reported (``fit.summary()["undetermined"]``).
* ``hold-all`` (the rule before): every undetermined axis held at the official value, refit, until none is left.
* ``hold-one``: the least determined axis (largest 1-sigma / prior 1-sigma) held, refit, until none is left.

Why ``map``: docs/retargeting.md ("The refit rule")."""


def refit(spec, side: str, frames, fit_idx, initial, rule: str = "map"):
    """The fit on ``fit_idx`` from ``initial`` (start and prior centre) under ``rule`` (:data:`RULES`).
    Returns ``(fit, held axes)``; the held axes are empty under ``map``."""
    from unidex_core.retarget.calibrate import prior_vector

    if rule not in RULES:
        raise ValueError(f"unknown refit rule {rule!r}; choose one of {', '.join(RULES)}")
    hold: list[str] = []
    while True:
        fit = calibrate(spec, side, frames, fit_idx, initial, hold)
        more = undetermined(fit, hold)
        if rule == "map" or not more:
            return fit, hold
        if rule == "hold-one":
            ratio = fit.uncertainty / prior_vector(fit.prior_sigma)
            more = [max(more, key=lambda a: ratio[AXES.index(a)])]
        hold += more


def offset_distance(a, b) -> tuple[float, float]:
    """(mm, deg) between two offsets."""
    from unidex_core.geometry import rotation_angle

    A, B = a.matrix(), b.matrix()
    return float(np.linalg.norm(A[:3, 3] - B[:3, 3]) * 1000), float(np.rad2deg(rotation_angle(A[:3, :3], B[:3, :3])))


def fmt_offset(o) -> str:
    return ("xyz = [" + ", ".join(f"{v:.4f}" for v in o.xyz) + "], rpy = ["
            + ", ".join(f"{v:.5f}" for v in o.rpy) + "]")


def sigma_str(c, hold=()) -> str:
    u = c.summary()["uncertainty"]
    val = {a: ("held" if a in hold else f"{u[a]:.1f}") for a in AXES}
    return " ".join(val[a] for a in AXES[:3]) + " / " + " ".join(val[a] for a in AXES[3:])


def run(hands, root: Path = SAMPLE, refit_all: bool = False, rule: str = "map") -> list[dict]:
    """One row per hand and side (see the module docstring). A side is refit (under ``rule``, :data:`RULES`) where
    the official offset's residual on the whole sample exceeds :data:`REFIT_ABOVE_MM` (every side with
    ``refit_all``)."""
    with sample_with_hands(hands, root) as (reg, clip, frames):
        fit_idx, held = split(len(frames))
        rows = []
        for h in hands:
            spec = reg.hands.get(h)
            for side in SIDES:
                off_old = official_offset(h, side)
                off_ship = spec.resolve_offset(side, "hot3d")
                r_old = residuals(clip, frames, spec, side, off_old)
                r = {"hand": h, "side": side, "official": list(off_old.as_vector()),
                     "shipped": list(off_ship.as_vector()),
                     "old_all_mm": float(np.nanmean(r_old)), "old_heldout_mm": float(np.nanmean(r_old[held])),
                     "frames": {"fit": [int(fit_idx[0]), int(fit_idx[-1])],
                                "held_out": [int(held[0]), int(held[-1])]}}
                if refit_all or r["old_all_mm"] > REFIT_ABOVE_MM:
                    fit, hold = refit(spec, side, frames, fit_idx, off_old, rule)
                    other = calibrate(spec, side, frames, held, off_old, hold)  # the other half, same held axes
                    r_fit = residuals(clip, frames, spec, side, fit.offset)
                    r.update({
                        "fit": fit.summary(), "fit_offset": list(fit.offset.as_vector()), "fit_hold": hold,
                        "fit_undetermined": undetermined(fit, hold),
                        "fit_sigma": sigma_str(fit, hold), "fit_toml": fmt_offset(fit.offset),
                        "fit_heldout_mm": float(np.nanmean(r_fit[held])), "fit_all_mm": float(np.nanmean(r_fit)),
                        "halves_apart": offset_distance(fit.offset, other.offset),
                        "other_half_undetermined": undetermined(other, hold),
                    })
                same_old = np.allclose(off_ship.as_vector(), off_old.as_vector(), atol=1e-9)
                r_ship = r_old if same_old else residuals(clip, frames, spec, side, off_ship)
                r["shipped_is_official"] = bool(same_old)
                r["shipped_all_mm"] = float(np.nanmean(r_ship))
                r["shipped_heldout_mm"] = float(np.nanmean(r_ship[held]))
                auto = calibrate(spec, side, frames, np.arange(len(frames)), off_ship)
                r["auto"], r["auto_sigma"] = auto.summary(), sigma_str(auto)
                rows.append(r)
                line = (f"{h:9s} {side:5s} official {r['old_all_mm']:5.1f} (held-out {r['old_heldout_mm']:5.1f})")
                if "fit" in r:
                    f = r["fit"]
                    line += (f" | refit on {r['frames']['fit']}: held-out {r['fit_heldout_mm']:5.1f} all "
                             f"{r['fit_all_mm']:5.1f} moved {f['moved_mm']:.0f} mm/{f['moved_deg']:.0f} deg sigma "
                             f"{r['fit_sigma']} held {','.join(hold) or '-'} undet "
                             f"{','.join(r['fit_undetermined']) or '-'}; halves apart "
                             f"{r['halves_apart'][0]:.1f} mm/{r['halves_apart'][1]:.1f} deg")
                line += (f" | shipped {r['shipped_all_mm']:5.1f} (held-out {r['shipped_heldout_mm']:5.1f}) | auto "
                         f"{auto.residual_after_mm:4.1f} moved {auto.moved[0]:.0f} mm/{auto.moved[1]:.0f} deg "
                         f"sigma {r['auto_sigma']} undet {','.join(r['auto']['undetermined']) or '-'}")
                print(line, flush=True)
                if "fit" in r:
                    print("    " + toml_entry(r).replace("\n", "\n    "), flush=True)
        return rows


def rotation_determined(r) -> bool:
    """A refit row whose rotation the fit frames determine (no rotation axis held or undetermined)."""
    return "fit" in r and not set(r["fit_hold"] + r["fit_undetermined"]) & {"roll", "pitch", "yaw"}


def wrist_corrections(rows) -> dict:
    """Is the cause one other wrist frame? If the official offsets had been tuned on a wrist frame rotated by a
    constant ``C`` from ours (``T_world_hand' = T_world_hand C``, the same for every hand), every refit would be
    ``R_refit = C^T R_official`` up to its uncertainty, the same ``C`` on every hand of a side. Per side: the
    correction ``R_refit R_official^T`` (angle, deg) of each refit whose rotation is fully determined, the largest
    angle between two hands' corrections, and the same for the wrist origin's shift ``c`` (``T_refit = [C c]
    T_official``; one other wrist frame would shift the origin alike on every hand too)."""
    from unidex_core.geometry import rotation_angle
    from unidex_core.specs import Offset

    out = {}
    for side in SIDES:
        C, c = {}, {}
        for r in rows:
            if r["side"] != side or not rotation_determined(r):
                continue
            T0 = Offset.from_vector(r["official"]).matrix()
            T1 = Offset.from_vector(r["fit_offset"]).matrix()
            C[r["hand"]] = T1[:3, :3] @ T0[:3, :3].T
            c[r["hand"]] = T1[:3, 3] - C[r["hand"]] @ T0[:3, 3]  # the wrist origin's shift, T1 = [C c] T0
        pairs = [(a, b) for i, a in enumerate(C) for j, b in enumerate(C) if i < j]
        out[side] = {"angle_deg": {h: float(np.rad2deg(rotation_angle(v, np.eye(3)))) for h, v in C.items()},
                     "max_between_hands_deg": max((float(np.rad2deg(rotation_angle(C[a], C[b]))) for a, b in pairs),
                                                  default=float("nan")),
                     "origin_shift_mm": {h: [float(x * 1000) for x in v] for h, v in c.items()},
                     "max_origin_shift_between_hands_mm": max((float(np.linalg.norm(c[a] - c[b]) * 1000)
                                                               for a, b in pairs), default=float("nan"))}
    return out


def common_correction_residuals(rows, root: Path = SAMPLE) -> dict:
    """The hypothesis of :func:`wrist_corrections` tried directly: per side, the mean correction ``C`` of the
    fully determined refits applied to every hand's official offset (``T = [C 0; 0 1] T_official``, a rotation
    of the wrist frame about its origin); (hand, side) -> mean fingertip residual (mm) on all frames."""
    from scipy.spatial.transform import Rotation

    from unidex_core.geometry import make_transform, rpy_from_rotation
    from unidex_core.specs import Offset

    hands = sorted({r["hand"] for r in rows})
    with sample_with_hands(hands, root) as (reg, clip, frames):
        out = {}
        for side in SIDES:
            Cs = []
            for r in rows:
                if r["side"] == side and rotation_determined(r):
                    R0 = Offset.from_vector(r["official"]).matrix()[:3, :3]
                    Cs.append(Offset.from_vector(r["fit_offset"]).matrix()[:3, :3] @ R0.T)
            if not Cs:
                continue
            C = make_transform(Rotation.from_matrix(np.stack(Cs)).mean().as_matrix(), np.zeros(3))
            for h in hands:
                T = C @ official_offset(h, side).matrix()
                off = Offset.from_vector(np.concatenate([T[:3, 3], rpy_from_rotation(T[:3, :3])]))
                out[f"{h} {side}"] = float(np.nanmean(residuals(clip, frames, reg.hands.get(h), side, off)))
        return out


def markdown(rows) -> str:
    out = ["| hand side | official offset: all / held-out (mm) | refit on frames 0-16: all / held-out (mm) | "
           "refit moved | refit 1-sigma x y z (mm) / r p y (deg) | refit undetermined | halves apart | "
           "shipped: all / held-out (mm) | auto-calibration from shipped: after (mm), moved, 1-sigma | "
           "auto undetermined |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        a = r["auto"]
        if "fit" in r:
            f = r["fit"]
            fit = (f"{r['fit_all_mm']:.1f} / {r['fit_heldout_mm']:.1f} | {f['moved_mm']:.0f} mm / "
                   f"{f['moved_deg']:.0f}° | {r['fit_sigma']} | {', '.join(r['fit_undetermined']) or '-'} | "
                   f"{r['halves_apart'][0]:.0f} mm / "
                   f"{r['halves_apart'][1]:.0f}°")
        else:
            fit = "not refit (official <= 9 mm) | - | - | - | -"
        out.append(
            f"| {r['hand']} {r['side']} | {r['old_all_mm']:.1f} / {r['old_heldout_mm']:.1f} | {fit} | "
            f"{r['shipped_all_mm']:.1f} / {r['shipped_heldout_mm']:.1f} | {a['after_mm']:.1f}, "
            f"{a['moved_mm']:.0f} mm / {a['moved_deg']:.0f}°, {r['auto_sigma']} | "
            f"{', '.join(a['undetermined']) or '-'} |")
    return "\n".join(out)


def offsets_markdown(rows) -> str:
    """The official and the shipped offsets of the refit sides (x y z in m, roll pitch yaw in rad, as hand.toml)."""
    def vec(v):
        return "[" + ", ".join(f"{x:.4f}" for x in v[:3]) + "] / [" + ", ".join(f"{x:.5f}" for x in v[3:]) + "]"

    out = ["| hand side | official xyz (m) / rpy (rad) | shipped (refit) xyz / rpy | axes frames 0-16 leave "
           "undetermined one by one, kept near the official value by the prior (x y z in the wrist frame; roll pitch "
           "yaw about the offset's own axes, not its Euler angles) |",
           "|---|---|---|---|"]
    for r in rows:
        if "fit" in r:
            out.append(f"| {r['hand']} {r['side']} | {vec(r['official'])} | {vec(r['shipped'])} | "
                       f"{', '.join(r['fit_hold'] + r['fit_undetermined']) or '-'} |")
    return "\n".join(out)


def toml_entry(r) -> str:
    """The ``hot3d`` line of a refit row for ``hand.toml``, with its provenance comment."""
    def num(v, d):
        text = [f"{round(x, d) + 0.0:g}" for x in v]  # + 0.0: no -0
        return ", ".join(t if "." in t else t + ".0" for t in text)

    u = r["fit_undetermined"]
    old = f"{r['old_all_mm']:.1f}"
    old = f"{r['old_all_mm']:.2f}" if old == "10.0" else old  # Shadow left, 9.98: under the bound, not at it
    lines = [f"# hot3d refit (official [{num(r['official'][:3], 4)}] / [{num(r['official'][3:], 5)}]: "
             f"{old} mm on the HOT3D sample):",
             "# calibrate_offset (as `unidex retarget --calibrate`, tools/hot3d_offsets.py, rule map) on frames 0-16 "
             "of the",
             f"# sample (Aria P0003, RGB stream); held-out frames 17-33: {r['fit_heldout_mm']:.1f} mm; 1-sigma "
             f"{r['fit_sigma']} mm/deg" + (";" if u else "")]
    if u:
        lines += [f"# {', '.join(u)} undetermined one by one (1-sigma over half the prior's); the prior keeps",
                  "# what those frames leave free near the official value"]
    v = r["fit_offset"]
    lines.append(f"hot3d = {{ xyz = [{num(v[:3], 4)}], rpy = [{num(v[3:], 5)}] }}")
    return "\n".join(lines)


def compare_rules(hands, root: Path = SAMPLE) -> list[dict]:
    """Each refit side (official over :data:`REFIT_ABOVE_MM`) fitted on the first half under every rule of
    :data:`RULES`: residual on all frames and on the held-out half, the move, the held axes, the LM iterations."""
    with sample_with_hands(hands, root) as (reg, clip, frames):
        fit_idx, held = split(len(frames))
        out = []
        for h in hands:
            spec = reg.hands.get(h)
            for side in SIDES:
                off = official_offset(h, side)
                r_old = residuals(clip, frames, spec, side, off)
                if np.nanmean(r_old) <= REFIT_ABOVE_MM:
                    continue
                row = {"hand": h, "side": side, "official_all_mm": float(np.nanmean(r_old))}
                for rule in RULES:
                    fit, hold = refit(spec, side, frames, fit_idx, off, rule)
                    res = residuals(clip, frames, spec, side, fit.offset)
                    row[rule] = {"all_mm": float(np.nanmean(res)), "heldout_mm": float(np.nanmean(res[held])),
                                 "moved": list(fit.moved), "held": hold, "iterations": fit.iterations}
                print(f"{h:9s} {side:5s} " + " | ".join(
                    f"{k} {row[k]['all_mm']:5.1f} / {row[k]['heldout_mm']:5.1f} held {','.join(row[k]['held']) or '-'}"
                    f" it {row[k]['iterations']}" for k in RULES), flush=True)
                out.append(row)
        return out


def rules_markdown(rows) -> str:
    out = ["| hand side | official: all | " + " | ".join(f"{k}: all / held-out (mm), held" for k in RULES) + " |",
           "|---|---|" + "---|" * len(RULES)]
    for r in rows:
        out.append(f"| {r['hand']} {r['side']} | {r['official_all_mm']:.1f} | " + " | ".join(
            f"{r[k]['all_mm']:.1f} / {r[k]['heldout_mm']:.1f}, {', '.join(r[k]['held']) or '-'}" for k in RULES)
            + " |")
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--root", type=Path, default=SAMPLE)
    p.add_argument("--hands", default=",".join(HANDS))
    p.add_argument("--json", type=Path)
    p.add_argument("--markdown", action="store_true")
    p.add_argument("--refit-all", action="store_true", help="refit every side, not only those over 9 mm")
    p.add_argument("--rule", choices=RULES, default="map", help="how the refit treats undetermined axes (RULES)")
    p.add_argument("--compare-rules", action="store_true",
                   help="only fit every refit side under every rule and print the residuals (Markdown)")
    a = p.parse_args(argv)
    if not a.root.is_dir():
        print(f"the HOT3D sample is not at {a.root}", file=sys.stderr)
        return 2
    hands = [h.strip() for h in a.hands.split(",") if h.strip()]
    if a.compare_rules:
        print(rules_markdown(compare_rules(hands, a.root)))
        return 0
    rows = run(hands, a.root, a.refit_all, a.rule)
    wc = wrist_corrections(rows)
    for side, w in wc.items():
        print(f"wrist-frame correction R_refit R_official^T, {side}: "
              + ", ".join(f"{h} {v:.0f} deg" for h, v in w["angle_deg"].items())
              + f"; at most {w['max_between_hands_deg']:.0f} deg apart between hands; origin shifts "
              + ", ".join(f"{h} {np.linalg.norm(v):.0f} mm" for h, v in w["origin_shift_mm"].items())
              + f", at most {w['max_origin_shift_between_hands_mm']:.0f} mm apart")
    common = common_correction_residuals(rows, a.root)
    old = {f"{r['hand']} {r['side']}": r["old_all_mm"] for r in rows}
    print("one mean wrist-frame correction per side applied to every official offset (mm, official -> corrected): "
          + "; ".join(f"{k} {old[k]:.1f} -> {v:.1f}" for k, v in common.items()))
    if a.json:
        a.json.write_text(json.dumps({"rows": rows, "wrist_corrections": wc, "common_correction_mm": common},
                                     indent=1))
    if a.markdown:
        print(markdown(rows))
        print()
        print(offsets_markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
