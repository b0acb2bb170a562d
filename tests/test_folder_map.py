"""The README folder map matches the tree: every package folder has a row, every module
of ``replication/`` is named in its folder's row, and nothing named there is missing."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "replication"
#: ``fig01.py`` ... ``fig10.py``: every numbered module between the two ends
RANGE = re.compile(r"`([A-Za-z_]+?)(\d+)\.py` \.\.\. `\1(\d+)\.py`")
NAME = re.compile(r"`([A-Za-z_][\w]*\.py|[A-Za-z_]\w*/)`")


def folder_map(readme: str) -> dict:
    """Row path (``replication/paper/``) -> the ``.py`` files and ``sub/`` folders its
    description names, ranges expanded."""
    section = readme.split("## Folder map", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 2 or not cells[0].startswith("`"):
            continue
        path, text = cells[0].strip("`"), " | ".join(cells[1:])
        named = set(NAME.findall(RANGE.sub("", text)))
        for stem, lo, hi in RANGE.findall(text):
            width = len(lo)
            named |= {f"{stem}{k:0{width}d}.py" for k in range(int(lo), int(hi) + 1)}
        rows[path] = named
    return rows


def tree() -> dict:
    """Package folder (``replication/paper/``) -> its modules and subpackages."""
    out = {}
    for init in sorted(PACKAGE.rglob("__init__.py")):
        folder = init.parent
        if "__pycache__" in folder.parts:
            continue
        rel = folder.relative_to(ROOT).as_posix() + "/"
        out[rel] = ({p.name for p in folder.glob("*.py")}
                    | {d.name + "/" for d in folder.iterdir() if (d / "__init__.py").is_file()})
    return out


def mismatches(rows: dict, actual: dict) -> list[str]:
    """What the map and the tree disagree on, one line each, naming the module."""
    problems = []
    for folder, files in actual.items():
        if folder not in rows:
            problems.append(f"package folder {folder} has no row in the README folder map")
            continue
        for name in sorted(files - rows[folder]):
            if name in ("__init__.py", "__main__.py") and folder != "replication/":
                continue
            problems.append(f"{folder}{name} is not in the README folder map")
    for folder, named in rows.items():
        if not folder.startswith("replication/"):
            continue
        if folder not in actual:
            problems.append(f"the README folder map has a row for {folder}, which is not a "
                            "package folder")
            continue
        for name in sorted(named - actual[folder]):
            problems.append(f"the README folder map names {folder}{name}, which does not exist")
    return problems


def test_readme_folder_map_matches_the_tree():
    problems = mismatches(folder_map((ROOT / "README.md").read_text()), tree())
    assert not problems, "\n".join(problems)


def test_other_rows_point_at_existing_paths():
    for path in folder_map((ROOT / "README.md").read_text()):
        assert (ROOT / path).exists(), path


def test_the_comparison_names_the_missing_and_the_extra_module():
    """The checker itself: a module added to the tree, or named but deleted, is reported
    by its path, so a failure says exactly which row to edit."""
    readme = ("## Folder map\n\n| path | what |\n|---|---|\n"
              "| `replication/engine/` | `model.py`, `gone.py` |\n"
              "| `replication/paper/claims/` | `fig01.py` ... `fig03.py` |\n\n## Usage\n")
    rows = folder_map(readme)
    assert rows["replication/paper/claims/"] == {"fig01.py", "fig02.py", "fig03.py"}
    actual = {"replication/engine/": {"model.py", "audit.py", "__init__.py"},
              "replication/paper/claims/": {"fig01.py", "fig02.py", "fig03.py", "fig04.py"},
              "replication/paper/figures/": {"figure1.py"}}
    assert mismatches(rows, actual) == [
        "replication/engine/audit.py is not in the README folder map",
        "replication/paper/claims/fig04.py is not in the README folder map",
        "package folder replication/paper/figures/ has no row in the README folder map",
        "the README folder map names replication/engine/gone.py, which does not exist"]
