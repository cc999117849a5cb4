"""Under --json, standard output carries only the document (issue 21, finding 7): whatever
a plugin prints while it is imported or while it runs goes to standard error."""

from __future__ import annotations

import json

import navkit.cli.commands as cli
import navkit.experiments.prediction_eval as prediction_eval
from navkit.cli.main import main

STRAIGHT_LINE = """\
time_limit_s = 3.0
[arena]
x = [0.0, 10.0]
y = [0.0, 10.0]
[robot]
start = [1.0, 5.0]
goal = [9.0, 5.0]
[[obstacles]]
positions = [[5.0, 8.0]]
radius_m = 0.15
motion = { name = "constant_velocity", velocity_m_s = [0.5, 0.0] }
"""


def chatty(original, words):
    """``original``, printing ``words`` on standard output first, as a plugin might."""

    def wrapper(*args, **kwargs):
        print(words)
        return original(*args, **kwargs)

    return wrapper


def test_plugins_json_is_only_the_document_when_a_plugin_prints_while_loading(monkeypatch, capsys):
    monkeypatch.setattr(cli, "_plugins_from", chatty(cli._plugins_from, "hello from a plugin's import"))
    assert main(["plugins", "--json", "--no-external-plugins"]) == 0
    captured = capsys.readouterr()
    document = json.loads(captured.out)  # nothing but the document
    assert any(c["name"] == "enhanced" or c["kind"] == "selector" for c in document["components"])
    assert "hello from a plugin's import" in captured.err


def test_predict_eval_json_is_only_the_document_when_a_predictor_prints_while_running(monkeypatch, capsys, tmp_path):
    path = tmp_path / "straight_line.toml"
    path.write_text(STRAIGHT_LINE)
    monkeypatch.setattr(cli, "evaluate_predictors", chatty(prediction_eval.evaluate_predictors, "tick!"))
    assert (
        main(
            [
                "predict-eval",
                str(path),
                "--predictors",
                "linear",
                "--trials",
                "1",
                "--horizon-s",
                "1.0",
                "--json",
                "--quiet",
                "--no-external-plugins",
            ]
        )
        == 0
    )
    captured = capsys.readouterr()
    document = json.loads(captured.out)
    assert [p["predictor"] for p in document["predictors"]] == ["linear"]
    assert "tick!" in captured.err


def test_without_json_a_plugins_print_stays_on_standard_output(monkeypatch, capsys):
    monkeypatch.setattr(cli, "_plugins_from", chatty(cli._plugins_from, "hello from a plugin's import"))
    assert main(["plugins", "--no-external-plugins"]) == 0
    assert "hello from a plugin's import" in capsys.readouterr().out
