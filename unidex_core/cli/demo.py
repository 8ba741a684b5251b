"""``unidex demo``: the installed hands, and a FAAS round trip for each of them.

A stand-in for the conversion demo of a later release: it shows that every installed hand plugin
loads, and that random in-limit joints and wrist poses survive FAAS encode -> decode exactly.
"""

from __future__ import annotations

import textwrap

import click
import numpy as np

from unidex_core.cli._app import cli


@cli.command("demo")
@click.option("--hand", "hands", multiple=True, help="Only this hand (repeatable). Default: every installed hand.")
@click.option("--seed", default=0, show_default=True, help="Seed of the random joints and wrist poses.")
@click.option("--samples", default=64, show_default=True, help="Random configurations per hand and side.")
def demo(hands: tuple[str, ...], seed: int, samples: int) -> None:
    """List the installed hands and round-trip random FAAS vectors for each."""
    from unidex_core import faas
    from unidex_core.cli.listing import hand_summary
    from unidex_core.errors import InputError
    from unidex_core.geometry import make_transform, rotation_from_rpy
    from unidex_core.registry import get_registry
    from unidex_core.testing.conformance import random_configurations

    reg = get_registry()
    names = list(hands) or reg.hands.names()
    if not names:
        raise InputError("no hands are installed; 'make demo' installs the first-party hands, "
                         "or: pip install unidex-hands-inspire")
    specs = [reg.hands.get(n) for n in names]

    click.echo(f"{len(specs)} hand(s) installed:")
    for s in specs:
        d = hand_summary(s)
        click.echo(f"  {d['name']:<10} {d['display_name']:<28} sides {','.join(d['sides']):<10} "
                   f"{d['joints']:>2} joints ({d['active_dof']} active), {len(d['fingers'])} fingers")

    click.echo(f"\nFAAS round trip ({samples} random in-limit configurations and wrist poses per side, seed {seed}):")
    click.echo(f"  {'hand':<10} {'side':<6} {'joints':>6} {'slots':>5} {'mimic':>5}  {'max |dq|':>10}  "
               f"{'max |dT|':>10}")
    rng = np.random.default_rng(seed)
    worst = 0.0
    example = None
    for spec in specs:
        for side in (s for s in faas.SIDE_ORDER if s in spec.sides):
            q = random_configurations(spec, side, samples, seed=int(rng.integers(1 << 31)))
            T = make_transform(rotation_from_rpy(rng.uniform(-np.pi, np.pi, (samples, 3))),
                               rng.normal(0.0, 0.3, (samples, 3)))
            vec, mask = faas.encode(spec, {side: q}, {side: T})
            q_back, T_back = faas.decode(spec, vec, sides=[side])[side]
            dq, dT = float(np.abs(q_back - q).max()), float(np.abs(T_back - T).max())
            worst = max(worst, dq, dT)
            fm = faas.faas_map(spec, side)
            click.echo(f"  {spec.name:<10} {side:<6} {len(fm.joint_names):>6} {int(fm.mask.sum()):>5} "
                       f"{len(fm.mimic):>5}  {dq:>10.2e}  {dT:>10.2e}")
            if example is None:
                example = (spec, side, q[0], vec[0], mask[0])

    spec, side, q0, v0, m0 = example
    names82 = faas.dim_names()
    click.echo(f"\nOne FAAS vector ({spec.name}/{side}, {int(m0.sum())} of 82 dims driven, the rest masked):")
    fm = faas.faas_map(spec, side)
    joint_of_dim = {faas.JOINTS[side].start + int(s): k for k, s in enumerate(fm.slots)}
    for i in np.flatnonzero(m0):
        k = joint_of_dim.get(int(i))
        src = f"  <- {fm.joint_names[k]} = {q0[k]:+.4f}" if k is not None else ""
        click.echo(f"  [{i:2d}] {names82[i]:<30} {v0[i]:+.4f}{src}")
    if len(specs) > 1:
        other = specs[1]
        o_side = side if side in other.sides else next(iter(other.sides))
        q_o, _ = faas.decode(other, v0, sides=[o_side])[o_side]
        click.echo(f"\nThe same vector decoded for {other.name}/{o_side} (cross-hand transfer, mimic enforced):")
        pairs = ", ".join(f"{n}={v:+.3f}" for n, v in zip(faas.faas_map(other, o_side).joint_names, q_o))
        click.echo(textwrap.fill(pairs, width=100, initial_indent="  ", subsequent_indent="  "))
    status = "ok" if worst < 1e-9 else "FAILED"
    click.echo(f"\nround trip {status}: largest error {worst:.2e}")
    if worst >= 1e-9:
        raise SystemExit(1)
