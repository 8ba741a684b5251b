"""A source's id has one owner, its spec: the registry refuses an entry point named otherwise, open_reader a
reader named otherwise, and the first-party readers take their name from their package's SPEC."""

from __future__ import annotations

import importlib
import sys
import types
from dataclasses import dataclass
from importlib import metadata

import pytest

from unidex_core import hookimpl, registry
from unidex_core.errors import SpecError
from unidex_core.specs import SourceSpec


def source_plugin(*names):
    mod = types.ModuleType("srcplug")

    @hookimpl
    def register_sources(register):
        for n in names:
            register(SourceSpec(name=n, display_name=n, reader="json:loads", modalities=("rgb",)))

    mod.register_sources = register_sources
    return mod


@dataclass
class _Dist:
    name: str
    version: str = "1.0"


class _EP:
    def __init__(self, name, obj):
        self.name, self.group, self.dist, self._obj, self.value = name, "unidex", _Dist(f"dist-{name}"), obj, name

    def load(self):
        return self._obj


def _discover(monkeypatch, *eps):
    monkeypatch.setattr(metadata, "entry_points", lambda **kw: [ep for ep in eps if ep.group == kw["group"]])
    return registry.build_registry(discover=True)


def test_an_entry_point_named_unlike_its_source_is_a_clear_failure(monkeypatch):
    reg = _discover(monkeypatch, _EP("h2o-typo", source_plugin("h2o")), _EP("fine", source_plugin("fine")),
                    _EP("pair", source_plugin("one", "two")))
    assert reg.sources.names() == ["fine", "one", "two"]  # several sources: no single name to agree with
    (f,) = reg.failures
    assert f.name == "h2o-typo" and f.stage == "register_sources" and f.distribution == "dist-h2o-typo"
    assert ("entry point 'h2o-typo' (distribution dist-h2o-typo): registers source 'h2o'; the names must agree: "
            "rename the entry point to 'h2o' under [project.entry-points.unidex] in pyproject.toml") in f.error


def test_open_reader_refuses_a_reader_named_unlike_its_spec(unidex_registry):
    class Plugin:
        @hookimpl
        def register_sources(self, register):
            register(SourceSpec(name="toy2", display_name="Toy", reader=f"{__name__}:_Misnamed"))

    unidex_registry(Plugin())
    from unidex_core.sources import open_reader

    with pytest.raises(SpecError, match="reader .*:_Misnamed is named 'toy', the spec 'toy2'"):
        open_reader("toy2")


def _entry_points_of_source_plugins():
    from pathlib import Path

    if sys.version_info >= (3, 11):
        import tomllib
    else:  # Python 3.10
        import tomli as tomllib

    out = {}
    for pp in sorted((Path(__file__).parents[1] / "plugins").glob("unidex-sources-*/pyproject.toml")):
        out.update(tomllib.loads(pp.read_text())["project"]["entry-points"]["unidex"])
    return out


def test_first_party_readers_and_entry_points_are_named_by_their_spec():
    eps = _entry_points_of_source_plugins()  # the plugins' pyproject.toml: entry point name -> package
    assert len(eps) >= 5
    for ep_name, target in eps.items():
        spec = importlib.import_module(target).SPEC
        assert spec.name == ep_name and spec.load().name == ep_name, target


from unidex_core.sources.base import BaseSourceReader  # noqa: E402


class _Misnamed(BaseSourceReader):
    name = "toy"

    def can_read(self, root):
        return False
