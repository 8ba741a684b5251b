"""Hatchling build hook shared by the first-party plugin distributions (``plugins/unidex-*``).

Their wheels take the plugin package from the repository with ``force-include``; hatchling would
also *copy* those files into an editable install, so edits in the repository would not take
effect. For editable builds this hook replaces that map by an empty folder: the package is then
imported from the repository through ``dev-mode-dirs``.
"""

import tempfile

from hatchling.builders.hooks.plugin.interface import BuildHookInterface


class EditableFromRepository(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version, build_data):
        if self.target_name == "wheel" and version == "editable":
            self._empty = tempfile.TemporaryDirectory(prefix="unidex-editable-")
            build_data["force_include_editable"] = {self._empty.name: "_unidex_editable"}

    def finalize(self, version, build_data, artifact_path):
        empty = getattr(self, "_empty", None)
        if empty is not None:
            empty.cleanup()
