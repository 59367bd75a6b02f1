"""Files named in a configuration: resolved relative to the naming file, embedded with a digest."""

import hashlib

import pytest

from slabtrack.base.errors import ConfigError
from slabtrack.base.inputfiles import embed, is_embedded


def test_relative_path_resolves_against_base_dir_not_cwd(tmp_path, monkeypatch):
    cfg_dir = tmp_path / "project"
    cfg_dir.mkdir()
    (cfg_dir / "psd.csv").write_text("1,2\n")
    monkeypatch.chdir(tmp_path)  # a psd.csv here would be the wrong one
    (tmp_path / "psd.csv").write_text("wrong\n")
    e = embed("irregularity.psd_file", "psd.csv", cfg_dir)
    assert e["text"] == "1,2\n"
    assert e["path"] == str((cfg_dir / "psd.csv").resolve())
    assert e["sha256"] == hashlib.sha256(b"1,2\n").hexdigest()


def test_embedded_table_is_idempotent_and_digest_follows_content(tmp_path):
    f = tmp_path / "a.csv"
    f.write_text("x,eta\n0,0\n")
    e1 = embed("k", str(f), None)
    assert is_embedded(e1) and embed("k", e1, tmp_path / "elsewhere") == e1
    f.write_text("x,eta\n0,1\n")
    assert embed("k", str(f), None)["sha256"] != e1["sha256"]
    tampered = dict(e1, text="x,eta\n0,2\n")
    with pytest.raises(ConfigError, match=r"k\.sha256"):
        embed("k", tampered, None)


@pytest.mark.parametrize("content, match", [(b"\xff\xfe\x00bin", "not UTF-8 text"), (b"ab\x00cd", "NUL")])
def test_binary_files_are_refused(tmp_path, content, match):
    f = tmp_path / "b.csv"
    f.write_bytes(content)
    with pytest.raises(ConfigError, match=match):
        embed("irregularity.profile_file", str(f), None)


def test_missing_file_and_directory_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        embed("k", "nope.csv", tmp_path)
    with pytest.raises(ConfigError, match="must be a file"):
        embed("k", str(tmp_path), None)
    with pytest.raises(ConfigError, match="must be a file name"):
        embed("k", 3.0, None)
