"""Conformance checks any hand / source / policy plugin can run on itself.

Each ``check_*`` raises ``AssertionError`` with every problem listed, or returns a short report.
"""

from __future__ import annotations

import numpy as np

from unidex_core import faas
from unidex_core.faas import EXTRA_SLOTS, RESERVED_SLOTS
from unidex_core.specs import HandSpec, PolicySpec, SourceSpec

__all__ = ["check_hand", "check_source", "check_policy", "random_configurations"]


def random_configurations(spec: HandSpec, side: str, n: int, seed: int = 0) -> np.ndarray:
    """``(n, n_actuated)`` uniform in-limit configurations with mimic joints set from their masters."""
    info = spec.urdf_info(side)  # type: ignore[arg-type]
    fm = faas.faas_map(spec, side)
    lim = info.limits()
    lo = np.array([lim[j][0] for j in fm.joint_names])
    hi = np.array([lim[j][1] for j in fm.joint_names])
    rng = np.random.default_rng(seed)
    q = lo + (hi - lo) * rng.random((n, len(lo)))
    # draw the masters so that their slaves stay within their limits too
    mm = fm.mimic_map
    ilo, ihi = mm.independent_limits(info)
    for k, m in enumerate(mm.independent_index):
        if any(master == m for _, master, _, _ in mm.relations) and ilo[k] <= ihi[k]:
            q[:, m] = np.clip(q[:, m], ilo[k], ihi[k])
    return mm.enforce(q)


def check_hand(spec: HandSpec, n_samples: int = 64, kinematics: bool = False) -> dict:
    """Check a hand spec against its URDFs and the FAAS contract.

    Args:
        spec: the hand.
        n_samples: random configurations per side for the round trips.
        kinematics: also build the kinematic model and check fingertip FK is finite
            (needs the ``kinematics`` extra).
    """
    problems: list[str] = list(spec.check_assets())
    report: dict = {"hand": spec.name, "sides": {}}
    for side, hs in spec.sides.items():
        info = spec.urdf_info(side)
        slots = [fj.slot for fj in hs.faas.values()]
        if len(set(slots)) != len(slots):
            problems.append(f"{side}: FAAS slots are not unique")
        if any(s in RESERVED_SLOTS for s in slots):
            problems.append(f"{side}: FAAS map uses a reserved slot")
        covered = sorted(hs.faas)
        if covered != sorted(info.actuated_joints):
            problems.append(f"{side}: FAAS map covers {covered}, actuated joints are {sorted(info.actuated_joints)}")
            continue
        for name, (lo, hi) in info.limits().items():
            if not (np.isfinite(lo) and np.isfinite(hi)):
                problems.append(f"{side}: joint {name} has non-finite limits")
        q = random_configurations(spec, side, n_samples)
        fm = faas.faas_map(spec, side)
        follow = fm.mimic_map.enforce(q)
        for j, m, _, _ in fm.mimic:
            if not np.allclose(q[:, j], follow[:, j]):
                problems.append(f"{side}: mimic joint {fm.joint_names[j]} does not follow {fm.joint_names[m]}")
        rng = np.random.default_rng(1)
        from unidex_core.faas import matrix_from_rot6d
        from unidex_core.geometry import make_transform

        T = make_transform(matrix_from_rot6d(rng.normal(size=(n_samples, 6))), rng.normal(size=(n_samples, 3)))
        vec, mask = faas.encode(spec, {side: q}, {side: T})
        back_q, back_T = faas.decode(spec, vec, sides=[side])[side]
        if not np.allclose(back_q, q, atol=1e-9):
            problems.append(f"{side}: FAAS encode/decode does not round-trip joints")
        if not np.allclose(back_T, T, atol=1e-9):
            problems.append(f"{side}: FAAS encode/decode does not round-trip the wrist pose")
        if not np.allclose(vec[:, faas.JOINTS[side]][:, ~fm.mask], 0.0):
            problems.append(f"{side}: joint slots the hand does not drive carry values")
        used_extra = [s for s in slots if s in EXTRA_SLOTS]
        report["sides"][side] = {"joints": len(info.actuated_joints), "mimic": len(fm.mimic), "extra_slots": used_extra}
        if kinematics:
            from unidex_core.kinematics import load_hand_model

            model = load_hand_model(spec, side)
            tips = model.fingertips(q[:8]).detach().cpu().numpy()
            if tips.shape != (8, len(spec.fingers), 3) or not np.isfinite(tips).all():
                problems.append(f"{side}: fingertip FK gave shape {tips.shape} or non-finite values")
    if problems:
        raise AssertionError(f"hand '{spec.name}' does not conform:\n  " + "\n  ".join(problems))
    return report


def check_source(spec: SourceSpec) -> dict:
    """Check a source spec: its reader imports and exposes the source protocol."""
    problems = []
    reader = spec.load()
    for attr in ("sequences", "clips"):
        if not hasattr(reader, attr):
            problems.append(f"reader {spec.reader} has no '{attr}'")
    if getattr(reader, "name", None) != spec.name:
        problems.append(f"reader {spec.reader} is named {getattr(reader, 'name', None)!r}, not the spec's "
                        f"'{spec.name}' (set NAME = SPEC.name)")
    if problems:
        raise AssertionError(f"source '{spec.name}' does not conform:\n  " + "\n  ".join(problems))
    return {"source": spec.name}


def check_policy(spec: PolicySpec, build_presets: tuple[str, ...] = ("tiny",), batch_size: int = 2,
                 points: int = 256, hand: str = "inspire") -> dict:
    """Check a policy plugin against the contract (:mod:`unidex_core.policy.contract`).

    The family loads and has ``make_config``/``config_from_dict``/``build``; every listed preset exists in
    the spec; for each preset in ``build_presets`` the built model's parameter count equals the spec's, a
    config survives ``to_dict``/``config_from_dict``, the loss of a synthetic prepared batch is finite and
    has gradients, and ``predict_chunk`` returns ``(B, chunk_size, 82)`` finite values. A config with a
    ``hand`` field (policies that act in a hand's native joints) gets ``hand``.
    """
    import torch

    from unidex_core import faas
    from unidex_core.policy.train import make_normalizer

    problems = []
    family = spec.load()
    for attr in ("make_config", "config_from_dict", "build"):
        if not callable(getattr(family, attr, None)):
            problems.append(f"factory {spec.factory} has no callable '{attr}'")
    if not spec.presets:
        problems.append("the spec lists no presets")
    if problems:
        raise AssertionError(f"policy '{spec.name}' does not conform:\n  " + "\n  ".join(problems))
    results = {}
    for name in build_presets:
        preset = spec.preset(name)
        cfg = family.make_config(name)
        if hasattr(cfg, "hand") and cfg.hand is None:
            cfg = family.make_config(name, hand=hand)
        again = family.config_from_dict(cfg.to_dict())
        if again.to_dict() != cfg.to_dict():
            problems.append(f"preset '{name}': config_from_dict(to_dict()) changes the config")
        torch.manual_seed(0)
        model = family.build(cfg, make_normalizer())
        n = sum(p.numel() for p in model.parameters())
        if n != preset.parameters:
            problems.append(f"preset '{name}': the built model has {n:,} parameters, the spec says {preset.parameters:,}")
        h = int(cfg.chunk_size)
        batch = _policy_batch(hand, batch_size, h, points)
        loss = model.loss(batch, generator=torch.Generator().manual_seed(1))
        if not torch.isfinite(loss):
            problems.append(f"preset '{name}': loss is {float(loss)}")
        loss.backward()
        if not any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.parameters()):
            problems.append(f"preset '{name}': the loss has no gradient")
        with torch.no_grad():
            out = model.predict_chunk(batch, generator=torch.Generator().manual_seed(2))
        if tuple(out.shape) != (batch_size, h, faas.DIM) or not torch.isfinite(out).all():
            problems.append(f"preset '{name}': predict_chunk gave {tuple(out.shape)} (expected {(batch_size, h, faas.DIM)})")
        results[name] = n
    if problems:
        raise AssertionError(f"policy '{spec.name}' does not conform:\n  " + "\n  ".join(problems))
    return {"policy": spec.name, "parameters": results}


def _policy_batch(hand: str, batch_size: int, horizon: int, points: int) -> dict:
    """A prepared batch (:func:`unidex_core.policy.batch.prepare_batch`) of a smooth trajectory of ``hand``."""
    import numpy as np
    import torch

    from unidex_core.policy.batch import ChunkSpec, TorchNormalizer, prepare_batch
    from unidex_core.policy.train import make_normalizer
    from unidex_core.registry import get_hand
    from unidex_core.testing.policy_data import episode_arrays, state_image

    ep = episode_arrays(get_hand(hand), batch_size + horizon, seed=0, points=points)
    idx = np.arange(batch_size)
    raw = {k: torch.as_tensor(ep[k][idx]) for k in
           ("observation.state", "observation.faas_mask", "observation.T_world_camera", "observation.pointcloud")}
    raw["action"] = torch.as_tensor(np.stack([ep["action"][i:i + horizon] for i in idx]))
    raw["action_is_pad"] = torch.zeros(batch_size, horizon, dtype=torch.bool)
    raw["task"] = [f"Use {hand.capitalize()} hands to grab the mug."] * batch_size
    # the camera image of image policies: (B, 3, 64, 64) in [0, 1], as WindowDataset decodes it
    raw["observation.images.ego"] = torch.as_tensor(
        state_image(ep["observation.state"][idx], (64, 64))).permute(0, 3, 1, 2).float() / 255.0
    return prepare_batch(raw, TorchNormalizer(make_normalizer()), ChunkSpec(horizon))
