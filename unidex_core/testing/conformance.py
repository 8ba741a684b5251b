"""Conformance checks any hand / source / policy plugin can run on itself.

Each ``check_*`` raises ``AssertionError`` with every problem listed, or returns a short report.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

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


def check_source(spec: SourceSpec, frames: int = 6, size: tuple[int, int] = (64, 48), two_hands: bool = True,
                 options: dict | None = None, workdir: str | Path | None = None) -> dict:
    """Check a source plugin: its reader factory builds a conforming reader, which reads back what the
    source's own synthetic writer (``SourceSpec.synthetic``) stored.

    The writer is given a :func:`unidex_core.synthetic.make_recording` of ``frames`` frames of ``size``
    (``(width, height)``; both hands when ``two_hands``) and stores it in the source's layout under a
    temporary folder (or ``workdir``). The reader must then (see :func:`_read_back`): recognise the folder
    (``can_read``) and report no error in ``problems``; yield every frame once, in order, with strictly
    increasing timestamps ``1 / fps`` apart (the clip's ``fps``: a layout with a fixed frame rate, such as
    H2O's 30 fps, keeps its own); give the recording's
    intrinsics (scaled to the frame's ``image_size``), its camera motion and, in the camera frame, its
    ``(21, 3)`` keypoints per recorded side (the other side not valid); a rigid ``T_world_hand`` (orthonormal
    rotation, determinant 1) per valid hand; and, for each modality the spec declares, that modality on
    every frame with the recording's depth, hand mask, colours and language.

    Keypoints and camera motion are compared in the camera frame, so a reader may place its world anywhere.
    A source without a synthetic writer gets the reader checks only, and the report says so
    (``round_trip`` is ``None``).

    Args:
        spec: the source.
        frames, size, two_hands: the synthetic recording.
        options: keyword options for the reader factory (e.g. ``{"mano_dir": ...}``).
        workdir: where the writer writes (kept); default: a temporary folder (removed).

    Returns:
        ``{"source": name, "round_trip": None | {...measured errors...}, "skipped": reason (only when None)}``.

    Raises:
        AssertionError: listing every problem found.
    """
    import tempfile

    from unidex_core.errors import UnidexError
    from unidex_core.sources import reader_from_spec

    try:
        reader = reader_from_spec(spec, **(options or {}))
    except UnidexError as err:
        raise AssertionError(f"source '{spec.name}' does not conform:\n  {err}") from None
    report: dict = {"source": spec.name, "round_trip": None}
    if not spec.synthetic:
        report["skipped"] = ("the source offers no synthetic writer (SourceSpec.synthetic), so its reader was not "
                             "run on data")
        return report
    from unidex_core.specs import import_object
    from unidex_core.synthetic import make_recording

    try:
        write = import_object(spec.synthetic, f"synthetic writer of source '{spec.name}'")
    except UnidexError as err:
        raise AssertionError(f"source '{spec.name}' does not conform:\n  {err}") from None
    rec = make_recording(frames=frames, size=size, two_hands=two_hands)
    with tempfile.TemporaryDirectory(prefix="unidex-check-source-") as tmp:
        root = Path(workdir) if workdir is not None else Path(tmp) / "data"
        written = write(rec, root)
        root = Path(written) if written is not None else root
        problems, measured = _read_back(spec, reader, rec, root)
    if problems:
        raise AssertionError(f"source '{spec.name}' does not conform (reading back what its synthetic writer "
                             f"{spec.synthetic} stored):\n  " + "\n  ".join(problems))
    report["round_trip"] = measured
    if workdir is not None:
        report["workdir"] = str(root)
    return report


# tolerances of the read-back: what a lossless layout keeps (text with a few digits, depth in 16-bit millimetres or
# finer, lossy colour)
KEYPOINT_TOL_M = 1e-4
CAMERA_TOL = 1e-5  # rotation entries and metres
DEPTH_TOL_M = 1e-3
MASK_AGREEMENT = 0.99
RGB_MEAN_ABS_TOL = 12.0  # of 255


def _rigid_problem(T: np.ndarray) -> str | None:
    """Why the ``(4, 4)`` ``T`` is not a rigid transform, or ``None``."""
    if not np.isfinite(T).all():
        return "has non-finite entries"
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6):
        return f"rotation is not orthonormal (max |R^T R - I| = {np.abs(R.T @ R - np.eye(3)).max():.2e})"
    if not np.isclose(np.linalg.det(R), 1.0, atol=1e-6):
        return f"rotation has determinant {np.linalg.det(R):.6f}, not 1 (a reflection)"
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
        return f"bottom row is {T[3].tolist()}, not [0, 0, 0, 1]"
    return None


def _read_back(spec: SourceSpec, reader, rec, root: Path) -> tuple[list[str], dict]:
    """Compare what ``reader`` reads under ``root`` with the recording ``rec`` the writer stored there."""
    from unidex_core.geometry import invert_transform, transform_points
    from unidex_core.sources import HAND_SIDES, scale_intrinsics

    problems: list[str] = []
    n = rec.rgb.shape[0]
    rec_size = (rec.rgb.shape[2], rec.rgb.shape[1])
    if not reader.can_read(root):
        problems.append(f"can_read({root}) is False for the folder the synthetic writer wrote")
    errors = [str(p) for p in reader.problems(root) if p.severity == "error"]
    problems += [f"problems() reports {e}" for e in errors]
    seqs = reader.sequences(root)
    if not seqs:
        return problems + [f"sequences() finds no sequence under {root}"], {}
    read = []  # (clip, frame)
    for clip in reader.clips(root):
        if not (np.isfinite(clip.fps) and clip.fps > 0):
            problems.append(f"clip {clip.sequence.id}/{clip.clip_id}: fps {clip.fps} is not a positive number")
        if "language" in spec.modalities and clip.language != rec.language:
            problems.append(f"clip {clip.sequence.id}/{clip.clip_id}: language {clip.language!r}, the recording's is "
                            f"{rec.language!r}")
        got = list(clip.frames())
        if len(got) != clip.num_frames:
            problems.append(f"clip {clip.sequence.id}/{clip.clip_id}: frames() yields {len(got)} frame(s), "
                            f"the clip says {clip.num_frames}")
        read += [(clip, f) for f in got]
    index = [f.index for _, f in read]
    if sorted(index) != list(range(n)):
        return problems + [f"the clips yield frame indices {index}, expected each of 0..{n - 1} once "
                           f"(the recording has {n} frames)"], {}
    frames_by_index = {f.index: f for _, f in read}
    ordered = [frames_by_index[i] for i in range(n)]
    ts = np.array([f.timestamp_s for f in ordered])
    dt = np.diff(ts)
    fps = read[0][0].fps
    if not (dt > 0).all():
        problems.append(f"timestamps are not strictly increasing: {ts.tolist()}")
    elif fps > 0 and not np.allclose(dt, 1.0 / fps, rtol=1e-3):
        problems.append(f"timestamps step by {dt.min():.6f}..{dt.max():.6f} s, the clips' {fps} fps is "
                        f"{1.0 / fps:.6f} s")
    kp_err = cam_err = depth_err = 0.0
    mask_agree, rgb_err = 1.0, 0.0
    T_c0_w = invert_transform(ordered[0].T_world_camera)
    rec_T_c0_w = invert_transform(rec.T_world_camera[0])
    for t, f in enumerate(ordered):
        where = f"frame {t}"
        bad = _rigid_problem(f.T_world_camera)
        if bad:
            problems.append(f"{where}: T_world_camera {bad}")
            continue
        # the camera's motion since frame 0 (independent of where the reader puts its world)
        motion = T_c0_w @ f.T_world_camera
        rec_motion = rec_T_c0_w @ rec.T_world_camera[t]
        cam_err = max(cam_err, float(np.abs(motion - rec_motion).max()))
        if tuple(f.image_size) != rec_size:
            K_rec = scale_intrinsics(rec.K, rec_size, tuple(f.image_size))
        else:
            K_rec = rec.K
        if not np.allclose(f.K, K_rec, rtol=1e-6, atol=1e-6):
            problems.append(f"{where}: K is {f.K.tolist()}, the recording's (for {tuple(f.image_size)}) is "
                            f"{K_rec.tolist()}")
        T_c_w = invert_transform(f.T_world_camera)
        rec_T_c_w = invert_transform(rec.T_world_camera[t])
        for side in HAND_SIDES:
            recorded = bool(np.isfinite(rec.keypoints[side][t]).all())
            hand = f.hand(side)
            if not recorded:
                if hand.valid:
                    problems.append(f"{where}: the {side} hand is valid, the recording has none")
                continue
            if not hand.valid:
                problems.append(f"{where}: the {side} hand is not valid, the recording has it")
                continue
            if hand.keypoints.shape != (21, 3) or not np.isfinite(hand.keypoints).all():
                problems.append(f"{where}: {side} keypoints have shape {hand.keypoints.shape} or non-finite values")
                continue
            kp_c = transform_points(T_c_w, hand.keypoints[None])[0]
            rec_c = transform_points(rec_T_c_w, rec.keypoints[side][t][None])[0]
            kp_err = max(kp_err, float(np.abs(kp_c - rec_c).max()))
            bad = _rigid_problem(hand.T_world_hand)
            if bad:
                problems.append(f"{where}: {side} T_world_hand {bad}")
        for modality in ("rgb", "depth", "mask"):
            if modality in spec.modalities and getattr(f, modality) is None:
                problems.append(f"{where}: the spec declares '{modality}' but the frame has no {modality} loader")
        if tuple(f.image_size) != rec_size:
            continue  # a source that resizes: pixel values are not compared (K was)
        h, w = rec_size[1], rec_size[0]
        if f.depth is not None:
            d = f.depth()
            if d is None or d.shape != (h, w):
                problems.append(f"{where}: depth() gave {None if d is None else d.shape}, expected {(h, w)}")
            else:
                depth_err = max(depth_err, float(np.abs(np.asarray(d, np.float64) - rec.depth[t]).max()))
        if f.mask is not None:
            m = f.mask()
            if m is None or m.shape != (h, w):
                problems.append(f"{where}: mask() gave {None if m is None else m.shape}, expected {(h, w)}")
            else:
                mask_agree = min(mask_agree, float((np.asarray(m, bool) == rec.hand_mask[t]).mean()))
        if f.rgb is not None:
            c = f.rgb()
            if c is None or c.shape != (h, w, 3) or c.dtype != np.uint8:
                problems.append(f"{where}: rgb() gave {None if c is None else (c.shape, c.dtype)}, expected "
                                f"{(h, w, 3)} uint8")
            else:
                rgb_err = max(rgb_err, float(np.abs(c.astype(float) - rec.rgb[t]).mean()))
    for name, value, tol, unit in (("keypoints (camera frame)", kp_err, KEYPOINT_TOL_M, "m"),
                                   ("camera motion", cam_err, CAMERA_TOL, ""),
                                   ("depth", depth_err, DEPTH_TOL_M, "m"),
                                   ("rgb (mean per frame)", rgb_err, RGB_MEAN_ABS_TOL, "of 255")):
        if value > tol:
            problems.append(f"{name} differ from the recording's by up to {value:.3g} {unit} (tolerance {tol:g})")
    if mask_agree < MASK_AGREEMENT:
        problems.append(f"the hand mask agrees with the recording's on {mask_agree:.1%} of the pixels "
                        f"(at least {MASK_AGREEMENT:.0%} expected)")
    measured = {"sequences": len(seqs), "clips": len({(c.sequence.id, c.clip_id) for c, _ in read}),
                "fps": fps, "recorded_fps": rec.fps,
                "frames": n, "max_keypoint_error_m": kp_err, "max_camera_error": cam_err,
                "max_depth_error_m": depth_err, "min_mask_agreement": mask_agree, "max_rgb_mean_abs_error": rgb_err}
    return problems, measured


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
            problems.append(f"preset '{name}': the built model has {n:,} parameters, "
                            f"the spec says {preset.parameters:,}")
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
            problems.append(f"preset '{name}': predict_chunk gave {tuple(out.shape)} "
                            f"(expected {(batch_size, h, faas.DIM)})")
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
    raw: dict[str, Any] = {k: torch.as_tensor(ep[k][idx]) for k in
           ("observation.state", "observation.faas_mask", "observation.T_world_camera", "observation.pointcloud")}
    raw["action"] = torch.as_tensor(np.stack([ep["action"][i:i + horizon] for i in idx]))
    raw["action_is_pad"] = torch.zeros(batch_size, horizon, dtype=torch.bool)
    raw["task"] = [f"Use {hand.capitalize()} hands to grab the mug."] * batch_size
    # the camera image of image policies: (B, 3, 64, 64) in [0, 1], as WindowDataset decodes it
    raw["observation.images.ego"] = torch.as_tensor(
        state_image(ep["observation.state"][idx], (64, 64))).permute(0, 3, 1, 2).float() / 255.0
    return prepare_batch(raw, TorchNormalizer(make_normalizer()), ChunkSpec(horizon))
