"""Validate an installed plugin with the conformance kit (``unidex validate-plugin NAME``, as npe2's ``validate``).

A plugin is named by its entry-point name (``[project.entry-points.unidex]``, the NAME column of
``unidex plugins``, e.g. ``inspire``) or by its distribution name (``unidex-hands-inspire``; every entry
point of that distribution is validated). Each hand, source and policy the plugin registers gets its
``check_*`` (:mod:`unidex_core.testing.conformance`), and a plugin answering ``detect_source`` must
recognise the folder its source's synthetic writer wrote; a plugin that failed to load or whose hook raised
fails with that error.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from unidex_core.errors import UnknownNameError

__all__ = ["CheckResult", "validate_plugin", "plugin_names"]


@dataclass
class CheckResult:
    """One check of one plugin.

    Attributes:
        plugin: entry-point (plugin) name.
        kind: ``"load"`` (the plugin imported and its hooks ran), ``"hand"``, ``"source"``, ``"detect"`` (its
            ``detect_source`` names the source for the folder the source's synthetic writer wrote) or ``"policy"``.
        name: the hand, source or policy checked (the plugin's name for ``load``).
        ok: whether it passed.
        problems: what is wrong, one line each (empty when ``ok``).
        report: what the check measured (the ``check_*`` return value).
        note: a remark on a passing check (e.g. a part the kit could not run).
    """

    plugin: str
    kind: str
    name: str
    ok: bool
    problems: list[str] = field(default_factory=list)
    report: dict = field(default_factory=dict)
    note: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


def _norm(name: str) -> str:
    """A distribution name as PEP 503 compares them (case, ``_`` and ``.`` do not matter)."""
    return name.lower().replace("_", "-").replace(".", "-")


def plugin_names(reg) -> list[str]:
    """Every name ``validate_plugin`` accepts: entry-point names and distribution names (sorted, unique)."""
    names = {p.name for p in reg.plugins()} | {f.name for f in reg.failures}
    names |= {p.distribution for p in reg.plugins() if p.distribution}
    names |= {f.distribution for f in reg.failures if f.distribution}
    return sorted(names)


def _problems(err: BaseException) -> list[str]:
    """The problem lines of a ``check_*`` AssertionError (its first line names the spec), or the error itself."""
    if isinstance(err, AssertionError):
        lines = [ln.strip() for ln in str(err).splitlines()]
        return [ln for ln in lines[1:] if ln] or [lines[0] if lines else "check failed"]
    return [f"{type(err).__name__}: {err}"]


def _run(plugin: str, kind: str, name: str, check, *args: Any, **kwargs: Any) -> CheckResult:
    try:
        report = check(*args, **kwargs)
    except Exception as err:  # a plugin's bug is a failed check, not a crash of the validator
        return CheckResult(plugin, kind, name, False, _problems(err))
    return CheckResult(plugin, kind, name, True, report=report, note=str(report.get("skipped", "")))


_KINDS = {"register_hands": "hands", "register_sources": "sources", "register_policies": "policies"}


def _load_check(info) -> CheckResult:
    """A plugin that loaded: it implements at least one hook, and each register hook registered something."""
    problems = []
    if not info.hooks:
        problems.append("implements no unidex hook (register_hands, register_sources, register_policies, "
                        "register_commands, detect_source): check the entry point's module and the @hookimpl markers")
    for hook, kind in _KINDS.items():
        if hook in info.hooks and not info.provides.get(kind):
            problems.append(f"its {hook} hook registered no {kind[:-1] if kind != 'policies' else 'policy'}")
    return CheckResult(info.name, "load", info.name, not problems, problems, report={"hooks": list(info.hooks)})


def _source_checks(reg, info, spec) -> list[CheckResult]:
    """``check_source``, then (when the plugin answers ``detect_source`` and the source has a synthetic writer)
    whether the plugin's own ``detect_source`` names the source for the folder its writer wrote."""
    import tempfile
    from pathlib import Path

    from unidex_core.testing.conformance import check_source

    with tempfile.TemporaryDirectory(prefix="unidex-validate-") as tmp:
        workdir = Path(tmp) / "data"
        result = _run(info.name, "source", spec.name, check_source, spec, workdir=workdir)
        root = Path(result.report.pop("workdir", workdir))  # the folder goes with the temporary one
        plugin = reg.pm.get_plugin(info.name)
        impls = [i for i in reg.pm.hook.detect_source.get_hookimpls() if i.plugin is plugin]
        if not (result.ok and result.report.get("round_trip") and impls):
            return [result]
        try:
            answer = impls[0].function(path=root)
        except Exception as err:
            return [result, CheckResult(info.name, "detect", spec.name, False,
                                        [f"detect_source raised {type(err).__name__}: {err} for the folder the "
                                         f"synthetic writer wrote"])]
    if answer != spec.name:
        return [result, CheckResult(info.name, "detect", spec.name, False,
                                    [f"detect_source answered {answer!r} for the folder the synthetic writer "
                                     f"wrote, not '{spec.name}'"])]
    return [result, CheckResult(info.name, "detect", spec.name, True, report={"answer": answer})]


def validate_plugin(name: str, reg=None, kinematics: bool = False) -> dict:
    """Run the conformance kit on the installed plugin ``name`` (entry-point or distribution name).

    Args:
        name: the plugin, as ``unidex plugins`` lists it (NAME or DISTRIBUTION).
        reg: the registry (default: the process-wide one).
        kinematics: also build each hand's kinematic model (``check_hand(kinematics=True)``).

    Returns:
        ``{"name", "plugins": [{"name", "distribution", "version"}], "checks": [CheckResult.to_dict()], "ok"}``.

    Raises:
        UnknownNameError: no installed plugin or distribution has that name (lists the valid ones).
    """
    from unidex_core.registry import get_registry
    from unidex_core.testing.conformance import check_hand, check_policy

    reg = reg if reg is not None else get_registry()
    key = _norm(name)
    infos = [p for p in reg.plugins() if p.name == name or (p.distribution and _norm(p.distribution) == key)]
    failures = [f for f in reg.failures if f.name == name or (f.distribution and _norm(f.distribution) == key)]
    if not infos and not failures:
        raise UnknownNameError("plugin", name, plugin_names(reg),
                               context="(an entry-point or distribution name, see 'unidex plugins')")
    checks: list[CheckResult] = []
    for f in failures:
        checks.append(CheckResult(f.name, "load", f.name, False, [f"{f.stage}: {f.error}"]))
    for info in infos:
        if not any(c.plugin == info.name for c in checks):
            checks.append(_load_check(info))
        for hand in info.provides.get("hands", ()):
            checks.append(_run(info.name, "hand", hand, check_hand, reg.hands.get(hand), kinematics=kinematics))
        for source in info.provides.get("sources", ()):
            checks += _source_checks(reg, info, reg.sources.get(source))
        for policy in info.provides.get("policies", ()):
            checks.append(_run(info.name, "policy", policy, check_policy, reg.policies.get(policy)))
    plugins = [{"name": p.name, "distribution": p.distribution, "version": p.version} for p in infos]
    plugins += [{"name": f.name, "distribution": f.distribution, "version": None} for f in failures
                if f.name not in {p.name for p in infos}]
    return {"name": name, "plugins": plugins, "checks": [c.to_dict() for c in checks],
            "ok": all(c.ok for c in checks)}
