"""Issue 24, items 1 and 4: the package may be reused and cited, and says its version.

* ``LICENSE`` is the BSD 3-Clause licence, and the package metadata names it by its
  SPDX identifier;
* ``CITATION.cff`` validates against the CFF 1.2.0 JSON schema (with ``cffconvert``,
  the Citation File Format project's own validator, which ships that schema), cites
  the package at its version, and lists the paper under ``references`` with the title
  and authors of the paper's source;
* ``replication --version``, the installed metadata, ``CITATION.cff`` and the newest
  entry of ``CHANGELOG.md`` all give the version of ``pyproject.toml``.
"""
import re
import tomllib
from importlib import metadata
from pathlib import Path

import cffconvert
import jsonschema
import pytest

from replication import cli

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
CFF_TEXT = (ROOT / "CITATION.cff").read_text()
PAPER = ROOT.parent / "shared" / "paper" / "consensus-feedback.tex"


def test_license_is_bsd_3_clause_and_named_in_the_metadata():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License")
    assert re.search(r"Copyright \(c\) \d{4}, \S", text)
    # the three conditions and the disclaimer, in the words of the SPDX licence text
    for words in ("Redistributions of source code must retain the above copyright notice",
                  "Redistributions in binary form must reproduce the above copyright notice",
                  "Neither the name of the copyright holder nor the names of its",
                  'THIS SOFTWARE IS PROVIDED BY THE COPYRIGHT HOLDERS AND CONTRIBUTORS "AS IS"'):
        assert words in " ".join(text.split()), words
    assert PROJECT["license"] == "BSD-3-Clause" and PROJECT["license-files"] == ["LICENSE"]
    installed = metadata.metadata("replication")
    assert installed["License-Expression"] == "BSD-3-Clause", "run make setup (metadata is stale)"


def test_citation_validates_against_the_cff_1_2_schema():
    cffconvert.Citation(CFF_TEXT).validate()
    # the validator can fail: the same file without its authors, or with a licence
    # that is no SPDX identifier, is refused
    for broken in (CFF_TEXT.replace("authors:\n  - name:", "maintainers:\n  - name:", 1),
                   CFF_TEXT.replace("license: BSD-3-Clause", "license: BSD")):
        assert broken != CFF_TEXT
        with pytest.raises(jsonschema.ValidationError):
            cffconvert.Citation(broken).validate()


def test_citation_cites_the_package_and_the_paper():
    cff = cffconvert.Citation(CFF_TEXT).cffobj   # the validator's own YAML reading
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == PROJECT["version"] and cff["license"] == PROJECT["license"]
    (paper,) = [r for r in cff["references"] if r["type"] == "article"]
    assert (paper["volume"], str(paper["issue"]), paper["year"]) == (35, "9", 2015)
    assert "Discrete and Continuous Dynamical Systems" in paper["journal"]
    if not PAPER.is_file():
        pytest.skip(f"the paper's source {PAPER} is not beside this checkout")
    tex = PAPER.read_text()
    assert paper["title"] == re.search(r"\\title\{(.+?)\}", tex).group(1)
    names = " ".join(re.findall(r"\\scshape ([^}]+)\}", tex))
    for author in paper["authors"]:
        assert f"{author['given-names']} {author['family-names']}" in names


def test_every_place_gives_the_same_version(capsys):
    version = PROJECT["version"]
    assert metadata.version("replication") == version
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"replication {version}"
    changelog = (ROOT / "CHANGELOG.md").read_text()
    releases = re.findall(r"^## \[(\d+\.\d+\.\d+)\] - (\d{4}-\d{2}-\d{2})$", changelog, re.M)
    assert releases and releases[0][0] == version, "the newest CHANGELOG entry is not this version"
    numbers = [tuple(map(int, v.split("."))) for v, _ in releases]
    assert numbers == sorted(set(numbers), reverse=True), "one entry per release, newest first"
