"""The ``unidex`` click group: lazy plugin commands, one-line errors, and the built-in commands (added through
the same ``register_commands`` hook plugins implement).
"""

from __future__ import annotations

import importlib
import sys

import click
import pluggy

from unidex_core import hookspecs
from unidex_core.errors import UnidexError


class UnidexGroup(click.Group):
    """Loads plugin commands lazily and turns library errors into one-line messages."""

    _plugin_commands_loaded = False

    def _load_plugin_commands(self) -> None:
        if UnidexGroup._plugin_commands_loaded:
            return
        UnidexGroup._plugin_commands_loaded = True
        from unidex_core.registry import get_registry

        try:
            reg = get_registry()
        except UnidexError:
            return  # reported by the command that needs the registry
        for impl in reg.pm.hook.register_commands.get_hookimpls():
            try:
                impl.function(cli=self)
            except Exception as err:  # a broken plugin must not break the CLI
                click.echo(f"warning: plugin '{reg.pm.get_name(impl.plugin)}' failed to add commands: {err}",
                           err=True)

    def list_commands(self, ctx):
        self._load_plugin_commands()
        return super().list_commands(ctx)

    def get_command(self, ctx, name):
        cmd = super().get_command(ctx, name)
        if cmd is None:
            self._load_plugin_commands()
            cmd = super().get_command(ctx, name)
        return cmd

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except UnidexError as err:
            if ctx.obj and ctx.obj.get("debug"):
                raise
            raise click.ClickException(str(err)) from None

    def resolve_command(self, ctx, args):
        cmd_name = args[0] if args else None
        if cmd_name and super().get_command(ctx, cmd_name) is None:
            self._load_plugin_commands()
        if cmd_name and self.get_command(ctx, cmd_name) is None and not cmd_name.startswith("-"):
            from unidex_core.errors import did_you_mean

            raise click.UsageError(
                f"No such command '{cmd_name}'{did_you_mean(cmd_name, self.list_commands(ctx))}. "
                f"Run 'unidex --help' for the list."
            )
        return super().resolve_command(ctx, args)


def _version() -> str:
    from unidex_core import __version__

    return __version__


@click.group(cls=UnidexGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(version=_version(), prog_name="unidex", message="%(prog)s %(version)s")
@click.option("--debug", is_flag=True, help="Show full tracebacks instead of one-line errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """UniDex: human hand-object videos to robot-executable trajectories for any dexterous hand."""
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    debug = "--debug" in (argv if argv is not None else sys.argv[1:])
    try:
        cli.main(args=argv, prog_name="unidex", standalone_mode=True)
    except UnidexError as err:  # raised outside a sub-command (e.g. while loading plugins)
        if debug:
            raise
        click.echo(f"Error: {err}", err=True)
        sys.exit(1)



BUILTIN_COMMAND_MODULES: tuple[str, ...] = (
    "unidex_core.cli.listing",
    "unidex_core.cli.sources",
    "unidex_core.cli.retarget",
    "unidex_core.cli.demo",
    "unidex_core.cli.convert",
    "unidex_core.cli.urdf",
    "unidex_core.cli.calibrate",
    "unidex_core.cli.policy",
    "unidex_core.cli.robot",
    "unidex_core.cli.view",
    "unidex_core.cli.augment",
    "unidex_core.cli.validate",
)
"""The modules of unidex-core's own commands: each implements the ``register_commands`` hook, as a plugin does."""


def add_builtin_commands(group: click.Group) -> None:
    """Add unidex-core's own commands to ``group`` through the ``register_commands`` hook.

    The built-in modules are plugins of a plugin manager of their own (not of the registry, so that they
    are there before, and without, plugin discovery); none of them imports this module.
    """
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    for name in BUILTIN_COMMAND_MODULES:
        pm.register(importlib.import_module(name), name=name)
    pm.hook.register_commands(cli=group)


add_builtin_commands(cli)
