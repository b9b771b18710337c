"""The trajectory, train and evaluate subcommands, through the real ``talkinghead`` CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from synthesis.frontend import available_backends, write_label_file
from synthesis.types import PAUSE, Phone, Trajectory
from talkinghead.cli import main
from tests.synthesis.corpus_data import SAMPLES, needs_samples

MAMA = (
    "0.000 0.100 sil\n0.100 0.187 m\n0.187 0.290 a\n0.290 0.377 m\n0.377 0.480 a\n0.480 0.600 sil\n"
)


def test_trajectory_from_a_label_file_at_100_fps(tmp_path: Path) -> None:
    labels = tmp_path / "mama.lab"
    labels.write_text(MAMA)
    out = tmp_path / "out.csv"
    assert main(["trajectory", "--labels", str(labels), "--fps", "100", "--out", str(out)]) == 0
    traj = Trajectory.from_csv(out)
    assert traj.names[0] == "lip_opening" and len(traj) == 61  # 0 .. 0.60 s at 100 fps
    np.testing.assert_allclose(np.diff(traj.times), 0.01, atol=1e-6)
    assert traj.at(0.1435)[0] <= 0.1 and traj.at(0.3335)[0] <= 0.1  # the m closures
    assert traj.at(0.2385)[0] > 0.5  # the a between them


def test_trajectory_textgrid_and_stdout(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    grid = tmp_path / "mama.TextGrid"
    write_label_file((Phone(PAUSE, 0.0, 0.1), Phone("m", 0.1, 0.2), Phone("a", 0.2, 0.35)), grid)
    assert main(["trajectory", "--labels", str(grid), "--model", "mean-targets"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "t,lip_opening,lip_protrusion,upper_lip_raise,jaw_rotation"
    assert len(lines) == 1 + 10  # 0 .. 0.36 s at 25 fps covers 0.35 s
    out = tmp_path / "traj.TextGrid"
    assert main(["trajectory", "--labels", str(grid), "--out", str(out)]) == 0
    assert Trajectory.from_textgrid(out).names[0] == "lip_opening"


def test_unknown_phone_and_bad_usage_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    labels = tmp_path / "bad.lab"
    labels.write_text("0 0.1 sil\n0.1 0.2 ʘ\n")
    assert main(["trajectory", "--labels", str(labels)]) == 2
    err = capsys.readouterr().err
    assert "ʘ" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert main(["trajectory"]) == 2
    assert "exactly one" in capsys.readouterr().err
    labels.write_text(MAMA)
    assert main(["trajectory", "--labels", str(labels), "--model", "cart"]) == 2
    assert "talkinghead train" in capsys.readouterr().err
    assert main(["trajectory", "--labels", str(labels), "--out", str(tmp_path / "x.txt")]) == 2


def test_trajectory_from_text_uses_the_front_end(capsys: pytest.CaptureFixture[str]) -> None:
    if "espeak" not in available_backends():
        pytest.skip("espeak-ng front end not available")
    assert main(["trajectory", "mama", "--fps", "50"]) == 0
    rows = capsys.readouterr().out.strip().splitlines()
    assert len(rows) > 10 and rows[1].startswith("0.000000,")


def test_train_then_synthesize_and_evaluate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = tmp_path / "cart.json"
    assert main(["train", "synthetic:40", "--out", str(model), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["model"] == "cart" and model.is_file()
    assert set(info["parameters"]) == {
        "lip_opening", "lip_protrusion", "upper_lip_raise", "jaw_rotation"
    }  # fmt: skip
    assert info["n_fell_back"] == len(info["fell_back"])
    labels = tmp_path / "mama.lab"
    labels.write_text(MAMA)
    assert main(["trajectory", "--labels", str(labels), "--model", str(model)]) == 0
    capsys.readouterr()
    assert main(["evaluate", "synthetic:12", "--model", str(model), "--folds", "3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["folds"] == 3 and set(result["scores"]) == {
        "model", "cohen-massaro", "cohen-massaro-table", "mean-targets"
    }  # fmt: skip
    assert main(["train", "synthetic:5", "--out", str(tmp_path / "cm.json"), "--model",
                 "cohen-massaro"]) == 0  # fmt: skip
    assert "theta" in capsys.readouterr().out


def test_train_rejects_a_missing_corpus(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", str(tmp_path / "nope"), "--out", str(tmp_path / "m.json")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["train", "synthetic:3", "--out", str(tmp_path / "m.joblib")]) == 2
    assert "m.json" in capsys.readouterr().err  # models are written as JSON data only


@needs_samples
def test_evaluate_on_the_shared_samples(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", str(SAMPLES), "--model", "cohen-massaro"]) == 0
    table = capsys.readouterr().out
    assert "cohen-massaro-table" in table and "mean-targets" in table
    assert "2 recordings, 2-fold by utterance" in table


def test_evaluate_by_recording_and_ready_models(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "synthetic:4", "--model", "mean-targets", "--by", "recording",
                 "--json"]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    assert result["by"] == "recording" and result["folds"] == 4
    assert result["held_out"] == "leave one recording out"
    assert set(result["scores"]) == {"model", "cohen-massaro", "cohen-massaro-table",
                                     "mean-targets"}  # fmt: skip
    # a ready model by name is scored as it is, not retrained: the table scores as the table
    assert main(["evaluate", "synthetic:3", "--model", "cohen-massaro-table", "--json"]) == 0
    table = json.loads(capsys.readouterr().out)
    assert table["scores"]["model"] == table["scores"]["cohen-massaro-table"]
    assert any("as saved" in n for n in table["notes"])
    assert main(["evaluate", "synthetic:3", "--model", "cohen-massaro", "--as-saved"]) == 0
    assert "cohen-massaro (model)" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exited:  # argparse's choices
        main(["evaluate", "synthetic:3", "--by", "phone"])
    assert exited.value.code == 2 and "invalid choice" in capsys.readouterr().err


@needs_samples
def test_train_on_two_folders_with_vowel_tokens(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.synthesis.corpus_data import EXTRA

    if not EXTRA.is_dir():
        pytest.skip(f"shared corpus extras not in {EXTRA}")
    out = tmp_path / "cm.json"
    argv = ["train", str(SAMPLES), str(EXTRA), "--model", "cohen-massaro", "--out", str(out)]
    assert main([*argv, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["recordings"] == 3 and info["vowel_tokens"] == 945 and info["tokens"] == 945
    saved = json.loads(out.read_text(encoding="utf-8"))
    assert saved["info"]["token_sets"] == {"JW12": 945}
    assert saved["info"]["speakers"] == ["F01", "jw11", "JW12"]
