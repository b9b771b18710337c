"""``--speech`` on real talking faces: the articulation of a recorded voice against the lips
seen on its video.

For each GRID clip of ``../shared/video-samples`` (a speaker's face and voice, 25 fps, and
the sentence in ``NAME.txt``), the sound track is decoded by ffmpeg and given to the command
itself, ``talkinghead trajectory --speech CLIP.wav --text "..." --lang en --out X.TextGrid``
(25 fps; the TextGrid carries the aligned phones too), once with the text-only model
(``cohen-massaro``, the default) and once with the audio-informed one
(``cohen-massaro-audio``), each in a process of its own as a user runs it. Their
``lip_opening`` is correlated with the speaker's visible inner-lip gap, measured from the
video by the project's landmark capture (:func:`capture.references.landmark_gap`:
landmarks 13-14 over the eye corners' distance), and ``jaw_rotation`` with the nose-chin
distance (:func:`capture.references.nose_chin`), frame by frame: over the whole clip, and
over the speech (from the first aligned phone to the last), where the speaker's rest (two of
them wait with the lips apart) is not in the score.

Nothing here is fitted on these clips: the models were fitted on the shared articulation
corpora, the aligner's settings on synthetic speech. ``oracle_*`` is the ceiling the whole
clip allows a model that rests at 0 outside the speech: the video's own gap inside the
speech, 0 outside.

The alignment is not the same from run to run: espeak-ng's synthesis of the same text differs
slightly from call to call (state carries over from one synthesis to the next), and the
DTW path can
flip where two matches cost nearly the same. ``spread`` aligns each clip ``REPEATS`` times in
one process (the library path of the same command) and gives the text model's lip r over
the speech, as mean and standard deviation.

Prints the figures as one JSON line (the last line).
Run: ``.venv/bin/python benchmarks/bench_speech_real.py``
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from envelope import emit

from capture import measure_video
from capture.references import landmark_gap, nose_chin
from synthesis.models import load_model
from synthesis.textgrid import read_phones_textgrid, trajectory_from_textgrid
from synthesis.types import PAUSE
from talkinghead.stages.speech import load_voice, voice_trajectory

CLIPS = Path(__file__).resolve().parents[2] / "shared" / "video-samples"
NAMES = ("bbaf2n", "brbk7n", "lbax4n")
MODELS = {"text": "cohen-massaro", "audio": "cohen-massaro-audio"}
LANG = "en"
REPEATS = 5


def _sound(clip: Path, out: Path) -> Path:
    import imageio_ffmpeg

    subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-i", str(clip), "-vn",
         "-ac", "1", str(out)],
        check=True,
    )  # fmt: skip
    return out


def _r(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    return round(float(np.corrcoef(a[ok], b[ok])[0, 1]), 3)


def _command(wav: Path, text: str, model: str, out: Path) -> tuple[Any, list[Any]]:
    """``trajectory --speech`` run as a user runs it: its trajectory and aligned phones."""
    args = ["trajectory", "--speech", str(wav), "--text", text, "--lang", LANG]
    args += ["--model", model, "--out", str(out)]
    done = subprocess.run(
        [sys.executable, "-m", "talkinghead", *args], capture_output=True, text=True, timeout=600
    )
    if done.returncode != 0:
        raise SystemExit(f"talkinghead {' '.join(args)} failed: {done.stderr.strip()}")
    return trajectory_from_textgrid(out), read_phones_textgrid(out)


def _speech_window(times: np.ndarray, phones: list[Any]) -> np.ndarray:
    speech = [p for p in phones if p.symbol != PAUSE]
    return np.asarray((times >= speech[0].start) & (times <= speech[-1].end))


def score_clip(name: str, folder: Path) -> dict[str, Any]:
    """The figures of one clip (see the module docstring)."""
    clip = CLIPS / f"{name}.mpg"
    track = measure_video(clip, keep_landmarks=True)
    assert track.landmarks is not None
    gap, chin = landmark_gap(track.landmarks), nose_chin(track.landmarks)
    times = track.times
    text = (CLIPS / f"{name}.txt").read_text(encoding="utf-8").strip()
    wav = _sound(clip, folder / f"{name}.wav")
    out: dict[str, Any] = {}
    for label, model in MODELS.items():
        traj, phones = _command(wav, text, model, folder / f"{name}_{label}.TextGrid")
        inside = _speech_window(times, phones)
        values = traj.at(times)
        lips = values[:, traj.names.index("lip_opening")]
        jaw = values[:, traj.names.index("jaw_rotation")]
        out[f"{label}_lip_r"] = _r(lips, gap)
        out[f"{label}_lip_r_speech"] = _r(lips[inside], gap[inside])
        out[f"{label}_jaw_r"] = _r(jaw, chin)
        out[f"{label}_jaw_r_speech"] = _r(jaw[inside], chin[inside])
        if label == "text":
            speech = [p for p in phones if p.symbol != PAUSE]
            out["speech_s"] = [round(speech[0].start, 3), round(speech[-1].end, 3)]
            out["oracle_lip_r"] = _r(np.where(inside, gap, 0.0), gap)
    text_model = load_model(MODELS["text"])
    repeated = []
    for _ in range(REPEATS):
        voice = load_voice(wav, text, LANG)
        inside = _speech_window(times, list(voice.utterance.phones))
        lips = voice_trajectory(text_model, voice, fps=track.fps).at(times)[:, 0]
        repeated.append(_r(lips[inside], gap[inside]))
    out["spread_text_lip_r_speech"] = {
        "mean": round(float(np.mean(repeated)), 3),
        "sd": round(float(np.std(repeated)), 3),
    }
    return out


def main() -> None:
    if not all((CLIPS / f"{n}.mpg").is_file() for n in NAMES):
        raise SystemExit(f"the shared clips are not in {CLIPS}")
    result: dict[str, Any] = {"clips": list(NAMES), "lang": LANG}
    with tempfile.TemporaryDirectory(prefix="bench-speech-real-") as tmp:
        per = {name: score_clip(name, Path(tmp)) for name in NAMES}
    result["per_clip"] = per
    first = next(iter(per.values()))
    keys = [k for k in first if k.endswith(("_r", "_r_speech")) and not k.startswith("spread")]
    for key in keys:
        result[f"mean_{key}"] = round(float(np.mean([p[key] for p in per.values()])), 3)
    spread = [p["spread_text_lip_r_speech"]["mean"] for p in per.values()]
    result["mean_spread_text_lip_r_speech"] = round(float(np.mean(spread)), 3)
    emit("speech_real", result)


if __name__ == "__main__":
    main()
