"""``list-hands``, ``list-sources``, ``list-policies``, ``show-hand``, ``plugins``, ``doctor``."""

from __future__ import annotations

import platform
import sys

import click

from unidex_core import hookimpl
from unidex_core.cli.helpers import emit_json


def _registry():
    from unidex_core.registry import get_registry

    return get_registry()


def hand_summary(spec) -> dict:
    return {
        "name": spec.name,
        "display_name": spec.display_name,
        "vendor": spec.vendor,
        "sides": sorted(spec.sides),
        "fingers": list(spec.fingers),
        "joints": spec.dof["joints"],
        "active_dof": spec.dof["active"],
        "license": spec.license,
        "distribution": spec.distribution,
    }


def _table(rows: list[dict], cols: list[str]) -> None:
    """Print ``rows`` as aligned columns; a key's trailing ``_`` (a derived display value) is not shown."""
    if not rows:
        return
    heads = {c: c.rstrip("_").upper() for c in cols}
    widths = {c: max(len(heads[c]), *(len(str(r[c])) for r in rows)) for c in cols}
    click.echo("  ".join(heads[c].ljust(widths[c]) for c in cols).rstrip())
    for r in rows:
        click.echo("  ".join(str(r[c]).ljust(widths[c]) for c in cols).rstrip())


def _listing(rows: list[dict], as_json: bool, empty: str, columns, cols: list[str]) -> None:
    """Print a ``list-*`` command's rows: as JSON (``as_json``), ``empty`` when there are none, else a table of
    ``cols`` after ``columns(row)`` adds the table's own columns to each row."""
    if as_json:
        emit_json(rows)
        return
    if not rows:
        click.echo(empty)
        return
    for r in rows:
        columns(r)
    _table(rows, cols)


def source_summary(spec) -> dict:
    return {"name": spec.name, "display_name": spec.display_name, "modalities": list(spec.modalities),
            "distribution": spec.distribution, "description": spec.description}


def policy_summary(spec) -> dict:
    return {"name": spec.name, "display_name": spec.display_name, "description": spec.description,
            "inputs": list(spec.inputs), "action_space": spec.action_space, "lerobot_type": spec.lerobot_type,
            "presets": [{"name": p.name, "parameters": p.parameters, "recipe": p.recipe,
                         "description": p.description} for p in spec.presets],
            "distribution": spec.distribution}


def _list_command(name: str, doc: str, table: str, summary, columns, empty: str, cols: list[str]) -> click.Command:
    """The ``list-*`` command ``name`` (help ``doc``): one ``summary(spec)`` row per spec of the registry's
    ``table`` (``hands``, ``sources`` or ``policies``), sorted by name, printed by :func:`_listing`."""

    @click.command(name, help=doc)
    @click.option("--json", "as_json", is_flag=True, help="Print JSON.")
    def command(as_json: bool) -> None:
        specs = getattr(_registry(), table)
        _listing([summary(specs.get(n)) for n in specs.names()], as_json, empty, columns, cols)

    return command


def _hand_columns(r: dict) -> None:
    r["sides_"] = ",".join(r["sides"])
    r["dof"] = f"{r['joints']} ({r['active_dof']} active)"
    r["fingers_"] = len(r["fingers"])


def _source_columns(r: dict) -> None:
    r["modalities_"] = ",".join(r["modalities"])


def _policy_columns(r: dict) -> None:
    r["inputs_"] = ",".join(r["inputs"])
    r["presets_"] = ", ".join(f"{p['name']} ({_human(p['parameters'])})" for p in r["presets"])


list_hands = _list_command(
    "list-hands", "List the installed robot hands (sorted by name).", "hands", hand_summary, _hand_columns,
    "No hands installed. Install one, e.g.: pip install unidex-hands-inspire",
    ["name", "display_name", "vendor", "sides_", "fingers_", "dof", "distribution"])
list_sources = _list_command(
    "list-sources", "List the installed human-data sources.", "sources", source_summary, _source_columns,
    "No sources installed. Install one, e.g.: pip install unidex-sources-hot3d",
    ["name", "display_name", "modalities_", "distribution"])
list_policies = _list_command(
    "list-policies", "List the installed policy families.", "policies", policy_summary, _policy_columns,
    "No policies installed.",
    ["name", "display_name", "inputs_", "action_space", "lerobot_type", "presets_", "distribution"])


def _human(n: int) -> str:
    for unit, div in (("B", 1e9), ("M", 1e6), ("k", 1e3)):
        if n >= div:
            return f"{n / div:.3g}{unit}"
    return str(n)


def hand_details(spec, sides) -> dict:
    from unidex_core.faas import faas_map, slot_label

    out = hand_summary(spec)
    out.update(upstream=spec.upstream, wrist_link=spec.wrist_link, description=spec.description, sides={})
    for side in sides:
        hs = spec.side(side)
        info = spec.urdf_info(side)
        fm = faas_map(spec, side)
        out["sides"][side] = {
            "urdf": str(spec.urdf_path(side)),
            "root_link": info.root_link,
            "fingertip_links": dict(zip(spec.fingers, hs.fingertip_links, strict=True)),
            "joints": [
                {
                    "name": n,
                    "lower": info.joint(n).lower,
                    "upper": info.joint(n).upper,
                    "mimic": (
                        {"master": info.joint(n).mimic.master, "multiplier": info.joint(n).mimic.multiplier,
                         "offset": info.joint(n).mimic.offset}
                        if info.joint(n).mimic else None
                    ),
                    "faas_slot": int(fm.slots[i]),
                    "faas_label": slot_label(int(fm.slots[i])),
                    "faas_scale": float(fm.scale[i]),
                    "faas_offset": float(fm.offset[i]),
                }
                for i, n in enumerate(info.actuated_joints)
            ],
            "calibrations": calibrations(spec, side),
        }
    return out


def calibrations(spec, side: str) -> dict[str, dict]:
    """Every dummy-base offset ``side`` has, by source id: the hand's own entries and those installed
    sources contribute; ``from`` says where the one in use comes from (``HandSpec.offset_origin``),
    ``overrides`` names a contributed one the hand's own entry wins over."""
    hs = spec.side(side)
    contributed = spec.contributed_offsets(side)
    out = {}
    for key in spec.offset_sources(side):
        origin = spec.offset_origin(side, key)
        row = {"xyz": list(origin.offset.xyz), "rpy": list(origin.offset.rpy), "from": origin.describe()}
        if key in hs.retarget and key in contributed:
            row["overrides"] = contributed[key].by
        out[key] = row
    return out


@click.command("show-hand")
@click.argument("name")
@click.option("--side", type=click.Choice(["left", "right"]), default=None, help="Only this side.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@click.option("--image", type=click.Path(dir_okay=False), default=None,
              help="Write a picture of the hand (PNG) to this file.")
def show_hand(name: str, side: str | None, as_json: bool, image: str | None) -> None:
    """Show a hand: joints, limits, mimic, fingertips, FAAS slots, calibrations."""
    spec = _registry().hands.get(name)
    from unidex_core.faas import SIDE_ORDER

    sides = [side] if side else [s for s in SIDE_ORDER if s in spec.sides]
    if image:
        from unidex_core.pictures import hand_picture

        hand_picture(spec, image, sides=sides)
        click.echo(f"wrote {image}", err=True)
        return
    d = hand_details(spec, sides)
    if as_json:
        emit_json(d)
        return
    click.echo(f"{spec.display_name} ({spec.name}) by {spec.vendor}; licence {spec.license}")
    click.echo(f"  {d['joints']} joints, {d['active_dof']} active; fingers: {', '.join(spec.fingers)}")
    click.echo(f"  upstream: {spec.upstream}; distribution: {spec.distribution}")
    for s, sd in d["sides"].items():
        click.echo(f"\n[{s}] {sd['urdf']} (root link {sd['root_link']}, wrist link {spec.wrist_link})")
        click.echo("  fingertips: " + ", ".join(f"{f}={link}" for f, link in sd["fingertip_links"].items()))
        rows = []
        for j in sd["joints"]:
            m = j["mimic"]
            rows.append({
                "joint": j["name"], "lower": f"{j['lower']:.4f}", "upper": f"{j['upper']:.4f}",
                "mimic": f"{m['multiplier']:g}*{m['master']}{m['offset']:+g}" if m else "-",
                "slot": f"{j['faas_slot']} {j['faas_label']}",
                "scale/offset": f"{j['faas_scale']:g}/{j['faas_offset']:g}",
            })
        _table(rows, ["joint", "lower", "upper", "mimic", "slot", "scale/offset"])
        click.echo("  calibrations (dummy-base offset xyz m / rpy rad):")
        for src, c in sd["calibrations"].items():
            by = "" if src in spec.side(s).retarget else f"  from {c['from']}"
            over = f"  (the hand's entry; {c['overrides']} gives another)" if "overrides" in c else ""
            click.echo(f"    {src:8s} {c['xyz']} / {c['rpy']}{by}{over}")


@click.command("plugins")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def plugins_cmd(as_json: bool) -> None:
    """List loaded plugins, what they provide, and plugins that failed to load."""
    reg = _registry()
    loaded = [
        {"name": p.name, "distribution": p.distribution, "version": p.version, "hooks": list(p.hooks),
         "provides": {k: list(v) for k, v in p.provides.items()}}
        for p in reg.plugins()
    ]
    failed = [
        {"name": f.name, "distribution": f.distribution, "stage": f.stage, "error": f.error}
        for f in sorted(reg.failures, key=lambda f: f.name)
    ]
    if as_json:
        emit_json({"loaded": loaded, "failed": failed})
        return
    for p in loaded:
        prov = "; ".join(f"{k}: {', '.join(v)}" for k, v in p["provides"].items()) or "-"
        click.echo(f"{p['name']:<22} {p['distribution'] or '-'} {p['version'] or ''}  [{prov}]")
    for f in failed:
        click.echo(f"FAILED {f['name']} ({f['distribution'] or '-'}) at {f['stage']}: {f['error']}")
    if not loaded and not failed:
        click.echo("No plugins loaded.")


@click.command("doctor")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def doctor(as_json: bool) -> None:
    """Check the environment: versions, optional extras, plugin load errors, hand assets."""
    from unidex_core import __version__
    from unidex_core._optional import OPTIONAL, is_available

    reg = _registry()
    extras = [
        {"module": o.module, "purpose": o.purpose, "present": is_available(o.module),
         "install": o.install_command}
        for o in sorted(OPTIONAL.values(), key=lambda o: o.module)
    ]
    hand_problems = {}
    for n in reg.hands.names():
        probs = reg.hands.get(n).check_assets()
        if probs:
            hand_problems[n] = probs
    report = {
        "unidex_core": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "extras": extras,
        "plugin_failures": [{"name": f.name, "distribution": f.distribution, "stage": f.stage, "error": f.error}
                            for f in reg.failures],
        "hands": reg.hands.names(),
        "sources": reg.sources.names(),
        "policies": reg.policies.names(),
        "hand_problems": hand_problems,
    }
    if as_json:
        emit_json(report)
        return
    click.echo(f"unidex-core {__version__} on Python {report['python']} ({report['platform']})")
    click.echo("optional extras:")
    for e in extras:
        mark = "ok     " if e["present"] else "missing"
        tail = "" if e["present"] else f"  -> {e['install']}"
        click.echo(f"  {mark} {e['module']:<20} {e['purpose']}{tail}")
    click.echo(f"hands: {', '.join(report['hands']) or '(none)'}")
    click.echo(f"sources: {', '.join(report['sources']) or '(none)'}")
    click.echo(f"policies: {', '.join(report['policies']) or '(none)'}")
    for f in report["plugin_failures"]:
        click.echo(f"plugin FAILED: {f['name']} ({f['distribution'] or '-'}) at {f['stage']}: {f['error']}")
    for n, probs in hand_problems.items():
        for p in probs:
            click.echo(f"hand {n}: {p}")
    if not report["plugin_failures"] and not hand_problems:
        click.echo("no problems found")


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(list_hands)
    cli.add_command(list_sources)
    cli.add_command(list_policies)
    cli.add_command(show_hand)
    cli.add_command(plugins_cmd)
    cli.add_command(doctor)
