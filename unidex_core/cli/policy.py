"""``unidex train`` and ``unidex eval``."""

from __future__ import annotations

import json

import click

from unidex_core import hookimpl
from unidex_core.cli.helpers import emit_json, parse_options


@click.command("train")
@click.option("--policy", required=True, help="Policy name (unidex list-policies).")
@click.option("--preset", default="tiny", show_default=True, help="Model size and its default recipe.")
@click.option("--dataset", "datasets", multiple=True, required=True, type=click.Path(exists=True, file_okay=False),
              help="A UniDex dataset folder (repeatable: a mixture).")
@click.option("--weight", "weights", multiple=True, type=float, help="Sampling weight, one per --dataset, in order.")
@click.option("--episodes", "episodes", multiple=True, type=int,
              help="Training episodes to use, one per --dataset, in order (co-training grids).")
@click.option("--steps", default=300, show_default=True, type=click.IntRange(1))
@click.option("--batch-size", default=8, show_default=True, type=click.IntRange(1))
@click.option("--grad-accum", default=1, show_default=True, type=click.IntRange(1), help="Gradient accumulation.")
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Run folder.")
@click.option("--seed", default=0, show_default=True)
@click.option("--resume", is_flag=True, help="Continue the run in --out from its last checkpoint.")
@click.option("--init-from", "init_from", default=None, type=click.Path(exists=True, file_okay=False),
              help="Start from this run's (or checkpoint's) weights: post-training a pre-trained policy.")
@click.option("--recipe", default=None,
              help="A named recipe of the policy (e.g. posttrain: the paper's post-training; "
                   "list-policies shows them).")
@click.option("--lr", type=float, default=None, help="Override the learning rate.")
@click.option("--save-every", default=100, show_default=True, type=click.IntRange(1), help="Checkpoint every K steps.")
@click.option("--log-every", default=1, show_default=True, type=click.IntRange(1), help="Log every K steps.")
@click.option("--val-fraction", default=0.1, show_default=True, help="Episodes held out per dataset.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Set a policy config field (repeatable).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def train_cmd(policy, preset, datasets, weights, episodes, steps, batch_size, grad_accum, out, seed, resume, init_from,
              recipe, lr, save_every, log_every, val_fraction, sets, as_json, no_progress) -> None:
    """Train a policy on UniDex datasets (see docs/policies.md)."""
    from unidex_core.policy.train import TrainOptions, train

    overrides = {k: _value(v) for k, v in parse_options(sets).items()}
    summary = train(TrainOptions(
        policy=policy, datasets=list(datasets), out=out, preset=preset, steps=steps, batch_size=batch_size,
        weights=list(weights), episodes=list(episodes), seed=seed, resume=resume, recipe=recipe, lr=lr,
        grad_accum=grad_accum, save_every=save_every, log_every=log_every, val_fraction=val_fraction,
        overrides=overrides, progress=not no_progress and not as_json, init_from=init_from))
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"trained {summary['steps']} steps; final loss {summary['final_loss']:.4g}; run: {summary['run']}")


def _value(v: str):
    try:
        return json.loads(v)
    except json.JSONDecodeError:
        return v


@click.command("eval")
@click.option("--run", required=True, type=click.Path(exists=True, file_okay=False), help="Run folder.")
@click.option("--dataset", default=None, type=click.Path(exists=True, file_okay=False),
              help="Evaluate on every episode of this dataset (default: the run's held-out episodes).")
@click.option("--hand", default=None, help="Decode for this hand (zero-shot cross-hand transfer).")
@click.option("--batch-size", default=16, show_default=True, type=click.IntRange(1))
@click.option("--seed", default=0, show_default=True, help="Seed of the sampling noise.")
@click.option("--max-windows", default=None, type=click.IntRange(1), help="Evaluate at most N windows (evenly spaced).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def eval_cmd(run, dataset, hand, batch_size, seed, max_windows, as_json) -> None:
    """Evaluate a run: action error and fingertip error in mm."""
    from unidex_core.policy.evaluate import EvalOptions, evaluate

    res = evaluate(EvalOptions(run=run, dataset=dataset, hand=hand, batch_size=batch_size, seed=seed,
                               max_windows=max_windows))
    if as_json:
        emit_json(res)
        return
    click.echo(f"{res['policy']} on {res['dataset']} ({res['evaluated']}, {res['windows']} windows), "
               f"hand {res['hand']}")
    fe = res["fingertip_error_mm"]
    click.echo(f"  fingertip error: {fe:.2f} mm" if fe is not None else f"  fingertip error: n/a ({res.get('note')})")
    click.echo(f"  action MSE (normalised): {res['action_mse']:.4g}")
    for k, v in res["action_mse_by_group"].items():
        click.echo(f"    {k}: {v:.4g}" if v is not None else f"    {k}: n/a")


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(train_cmd)
    cli.add_command(eval_cmd)
