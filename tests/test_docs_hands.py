"""docs/hands.md's table of the hands agrees with the registry (names, vendors, DoF, fingers, licences)."""

from __future__ import annotations

from conftest import REPO
from hands_support import FIRST_PARTY_DOF, registry

DOC = REPO / "docs" / "hands.md"
COLUMNS = ["Hand", "Display name", "Vendor", "Joints / active", "Fingers", "Licence"]


def _table() -> dict[str, dict[str, str]]:
    lines = DOC.read_text(encoding="utf-8").splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("| Hand |"))
    assert [c.strip() for c in lines[header].strip("|").split("|")] == COLUMNS
    rows = {}
    for line in lines[header + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0].strip("`")] = dict(zip(COLUMNS, cells, strict=True))
    return rows


def test_table_lists_exactly_the_first_party_hands():
    assert sorted(_table()) == sorted(FIRST_PARTY_DOF)


def test_table_rows_match_the_registry():
    reg = registry()
    for name, row in _table().items():
        spec = reg.hands.get(name)
        expected = {
            "Hand": f"`{spec.name}`",
            "Display name": spec.display_name,
            "Vendor": spec.vendor,
            "Joints / active": f"{spec.dof['joints']} / {spec.dof['active']}",
            "Fingers": ", ".join(spec.fingers),
            "Licence": spec.license,
        }
        assert row == expected, f"docs/hands.md row of '{name}' is stale"
