"""Files that are not what a TOML reader should read: refused with one clear message naming
the file, never a hang (a FIFO waits for a writer), a RecursionError or a memory blow-up."""

from __future__ import annotations

import os
import threading

import pytest

import navkit.io.files as config
from navkit.cli.main import main
from navkit.errors import ConfigError
from navkit.io.files import read_toml


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path, capsys):
    fifo = tmp_path / "scenario.toml"
    os.mkfifo(fifo)
    result = {}
    worker = threading.Thread(
        target=lambda: result.setdefault(
            "status", main(["run", str(fifo), "--planner", "enhanced", "--out", str(tmp_path / "out")])
        ),
        daemon=True,
    )
    worker.start()
    worker.join(timeout=20)
    assert not worker.is_alive(), "reading a FIFO hung"
    err = capsys.readouterr().err
    assert result["status"] == 2 and f"{fifo}: expected a regular TOML file, found a FIFO, socket or device" in err


def test_a_deeply_nested_file_is_a_config_error(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ConfigError, match=r"deep.toml: nested too deeply to read"):
        read_toml(path)


def test_an_oversized_file_is_refused_before_it_is_read(tmp_path, monkeypatch):
    monkeypatch.setattr(config, "MAX_TOML_BYTES", 100)
    path = tmp_path / "big.toml"
    text = "# " + "x" * 200 + "\n"  # 203 bytes
    path.write_text(text)
    with pytest.raises(
        ConfigError, match=rf"big.toml: expected a TOML file of at most 100 bytes, found {len(text.encode())}"
    ):
        read_toml(path)


def test_a_directory_and_a_missing_file_keep_their_messages(tmp_path):
    with pytest.raises(ConfigError, match="expected a TOML file, found a directory"):
        read_toml(tmp_path)
    with pytest.raises(ConfigError, match="no such file"):
        read_toml(tmp_path / "absent.toml")
