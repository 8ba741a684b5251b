"""``unidex view``: browse a converted dataset in a web browser (viser), one frame at a time."""

from __future__ import annotations

import click

from unidex_core import hookimpl


@click.command("view")
@click.argument("dataset", type=click.Path(file_okay=False))
@click.option("--episode", default=0, show_default=True, type=int, help="Episode shown first (0-based).")
@click.option("--host", default="127.0.0.1", show_default=True)
@click.option("--port", default=8080, show_default=True, type=int,
              help="Port to serve on (the next free one when taken; 0: any free port).")
@click.option("--open", "open_browser", is_flag=True, help="Also open the page in this machine's web browser.")
@click.option("--max-points", default=30000, show_default=True, type=click.IntRange(min=1),
              help="Cloud points sent per frame (an even subsample of the stored cloud).")
def view_cmd(dataset, episode, host, port, open_browser, max_points):
    """Open a browser viewer of a dataset: point cloud, robot hand posed from the state, residuals, images.

    Serves http://HOST:PORT until Ctrl+C; no browser is needed on this machine (open the URL from
    anywhere that reaches it, e.g. through an SSH tunnel).
    """
    from unidex_core.viewer.app import DatasetViewer
    from unidex_core.viewer.frames import DatasetFrames

    frames = DatasetFrames(dataset)
    frames.check_episode(episode)  # a clear error before any server starts
    if host not in ("127.0.0.1", "localhost", "::1"):
        click.echo(f"warning: serving on {host}: anyone who can reach this machine can see the dataset", err=True)
    app = DatasetViewer(frames, episode=episode, host=host, port=port, max_points=max_points)
    click.echo(f"dataset viewer on {app.url}  ({frames.num_episodes} episodes; Ctrl+C to stop)")
    if open_browser:
        import webbrowser

        if not webbrowser.open(app.url):
            click.echo("note: no web browser found here; open the URL above yourself", err=True)
    import signal
    import time

    def _interrupt(*_):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _interrupt)  # `kill PID` stops it as cleanly as Ctrl+C
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        app.stop()
        click.echo("viewer stopped")


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(view_cmd)
