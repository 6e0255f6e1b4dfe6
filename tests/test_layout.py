"""The layout: imports run one way, between the packages and between the estimator's parts."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Each package may import those of lower rank only (README.md, "Layout").
PACKAGES = {"scenes": 0, "estimator": 1, "bridge": 2, "sim": 3, "pascal": 4, "simtwo_bridge": 5}

# The estimator's parts in the order a pose goes through them; its root modules (the estimate,
# the metrics, the option names) and the pose filter serve every part.
ESTIMATOR_PARTS = {"": 0, "tracking": 0, "data": 1, "model": 2, "markers": 3, "training": 4,
                   "evaluation": 5, "fit": 6, "cli": 7, "__init__": 7}  # fmt: skip

MAX_LINES = 520  # about 500: a module longer than that does several jobs


def _modules() -> list[Path]:
    return sorted(p for name in PACKAGES for p in (ROOT / name).rglob("*.py"))


def _dotted(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import in `path`, those inside functions too; relative imports
    resolved against the module's package."""
    module = _dotted(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base] if base else up)
            # `from estimator import data` imports estimator.data
            found += [(node.lineno, f"{base}.{a.name}") for a in node.names]
    return found


def _part(module: str) -> str:
    """The estimator part `module` (estimator.…) belongs to: '' for the root modules."""
    parts = module.split(".")
    if len(parts) == 1:
        return "__init__"
    if parts[1] in ESTIMATOR_PARTS and parts[1] != "":
        return parts[1]
    return ""


def test_packages_import_only_those_below_them() -> None:
    wrong = []
    for path in _modules():
        own = PACKAGES[path.relative_to(ROOT).parts[0]]
        for line, name in imports(path):
            top = name.split(".")[0]
            if top in PACKAGES and PACKAGES[top] > own:
                wrong.append(f"{path.relative_to(ROOT)}:{line}: imports {name}")
    assert not wrong, "\n".join(wrong)


def test_the_estimators_parts_import_only_those_before_them() -> None:
    wrong = []
    for path in sorted((ROOT / "estimator").rglob("*.py")):
        own = ESTIMATOR_PARTS[_part(_dotted(path))]
        for line, name in imports(path):
            if name.split(".")[0] != "estimator" or name.count(".") == 0:
                continue
            target = _part(name.rpartition(".")[0] if name.count(".") > 1 else name)
            if ESTIMATOR_PARTS[target] > own:
                wrong.append(f"{path.relative_to(ROOT)}:{line}: imports {name}")
    assert not wrong, "\n".join(wrong)


def test_every_subpackage_says_what_it_holds_and_may_import() -> None:
    for init in sorted(p for name in PACKAGES for p in (ROOT / name).rglob("__init__.py")):
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc, f"{init.relative_to(ROOT)} has no docstring"
        if init.parent.parent != ROOT:  # a subpackage
            assert "may import" in doc.lower(), f"{init.relative_to(ROOT)}: what may it import?"


def test_no_module_does_several_jobs_by_its_length() -> None:
    long = {str(p.relative_to(ROOT)): n for p in _modules()
            if (n := len(p.read_text().splitlines())) > MAX_LINES}  # fmt: skip
    assert not long, long


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from estimator.model import inference\n", ["estimator.model.inference"]),
        ("def f():\n    import sim.route as r\n", ["sim.route"]),
        ("from .heads import HeadSpec\n", ["estimator.model.heads.HeadSpec"]),
    ],
)
def test_the_import_reader_sees_every_form(tmp_path, source, expected, monkeypatch) -> None:
    folder = tmp_path / "estimator" / "model"
    folder.mkdir(parents=True)
    (folder / "x.py").write_text(source)
    monkeypatch.setitem(globals(), "ROOT", tmp_path)
    assert [name for _, name in imports(folder / "x.py")] == expected
