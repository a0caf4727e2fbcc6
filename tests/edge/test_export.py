"""The llama.cpp converter source: fetched once, checked against a pinned sha256 before use."""

from __future__ import annotations

import hashlib
import io
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

from litevla.edge import export

RELEASE = "9.9.9"


def fake_sdist(path: Path, script: str = "print('converter')\n") -> str:
    """A tarball laid out like llama-cpp-python's sdist; returns its sha256."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with tarfile.open(path, "w:gz") as tar:
        data = script.encode()
        member = tarfile.TarInfo(
            f"llama_cpp_python-{RELEASE}/vendor/llama.cpp/convert_hf_to_gguf.py"
        )
        member.size = len(data)
        tar.addfile(member, io.BytesIO(data))
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setattr(export, "cache_dir", lambda: tmp_path)
    monkeypatch.setattr(export, "version", lambda name: RELEASE)
    return tmp_path


def test_a_cached_archive_with_the_pinned_hash_is_extracted_and_marked(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    digest = fake_sdist(cache / "downloads" / f"llama_cpp_python-{RELEASE}.tar.gz")
    monkeypatch.setattr(export, "SDIST_SHA256", {RELEASE: digest})
    root = export.llama_cpp_source()
    assert (root / "convert_hf_to_gguf.py").read_text() == "print('converter')\n"
    assert (root / export.VERIFIED_FILE).read_text().strip() == digest


def test_an_archive_that_does_not_match_the_pin_is_removed_and_nothing_is_extracted(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    archive = cache / "downloads" / f"llama_cpp_python-{RELEASE}.tar.gz"
    fake_sdist(archive, "import os; os.system('echo replaced')\n")
    monkeypatch.setattr(export, "SDIST_SHA256", {RELEASE: "0" * 64})
    with pytest.raises(RuntimeError, match=r"not the pinned 0{64}.*nothing was extracted"):
        export.llama_cpp_source()
    assert not archive.exists()
    assert not (cache / f"llama.cpp-{RELEASE}").exists()


def test_an_unverified_older_extraction_is_replaced(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    digest = fake_sdist(cache / "downloads" / f"llama_cpp_python-{RELEASE}.tar.gz")
    monkeypatch.setattr(export, "SDIST_SHA256", {RELEASE: digest})
    stale = cache / f"llama.cpp-{RELEASE}"
    stale.mkdir()
    (stale / "convert_hf_to_gguf.py").write_text("print('unchecked')\n")
    root = export.llama_cpp_source()
    assert (root / "convert_hf_to_gguf.py").read_text() == "print('converter')\n"


def test_a_release_without_a_pinned_hash_is_refused(cache: Path) -> None:
    with pytest.raises(RuntimeError, match=f"{RELEASE} has no pinned sdist sha256"):
        export.llama_cpp_source()


def test_the_converter_wrapper_refuses_a_folder_without_the_pinned_hash(tmp_path: Path) -> None:
    (tmp_path / "convert_hf_to_gguf.py").write_text("raise SystemExit('converter code ran')\n")
    result = subprocess.run(
        [sys.executable, "-m", "litevla.edge.convert", str(tmp_path), str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert result.returncode != 0
    assert "lacks SDIST_SHA256" in result.stderr
    assert "converter code ran" not in result.stderr


def test_the_pinned_release_is_the_one_the_edge_extra_installs() -> None:
    pyproject = (Path(__file__).parents[2] / "pyproject.toml").read_text()
    assert all(f'"llama-cpp-python=={release}"' in pyproject for release in export.SDIST_SHA256)
