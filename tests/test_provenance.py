"""Provenance: the revision read from a checkout, from a wheel's build record, or stated unknown.

Each branch of the lookup is tested here; building a wheel (``pip install .``, which runs
``hatch_build.py``) is too slow for the suite and is described in the README.
"""

from __future__ import annotations

import json
import subprocess

import pytest

import arbitrary_time.provenance as prov


def test_checkout_revision_of_a_git_tree(tmp_path):
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "f").write_text("x")
    subprocess.run(["git", "-C", str(tmp_path), "add", "f"], check=True)
    subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t",
                    "commit", "-qm", "m"], check=True)
    head = subprocess.run(["git", "-C", str(tmp_path), "rev-parse", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    assert prov.checkout_revision(tmp_path) == {"git_revision": head, "dirty": False}
    (tmp_path / "f").write_text("changed")
    assert prov.checkout_revision(tmp_path)["dirty"] is True
    assert prov.checkout_revision(tmp_path / "nothing") is None


@pytest.fixture
def installed(monkeypatch, tmp_path):
    """Pretend the package is installed (no checkout) with its files in tmp_path."""
    monkeypatch.setattr(prov, "checkout_revision", lambda root: None)
    monkeypatch.setattr(prov, "package_folder", lambda: tmp_path)
    return tmp_path


def test_build_record_of_an_installed_wheel(installed):
    (installed / prov.BUILD_INFO).write_text(json.dumps({"git_revision": "ab" * 20,
                                                         "dirty": False}))
    info = prov.provenance()
    assert info == {"git_revision": "ab" * 20, "dirty": False, "source": "build"}
    assert "recorded when the package was built" in prov.describe_revision(info)


@pytest.mark.parametrize("content", [None, "not json", json.dumps({"git_revision": None})])
def test_no_record_says_unknown(installed, content):
    if content is not None:
        (installed / prov.BUILD_INFO).write_text(content)
    info = prov.provenance()
    assert info == {"git_revision": None, "dirty": None, "source": "unknown"}
    assert prov.describe_revision(info).startswith("git revision unknown")
    assert "None" not in prov.describe_revision(info)
