"""The speaker's calibration for capture and mimic: a saved normalizer or one fitted to a video
(a stage, so that ``mimic`` needs no command module)."""

from __future__ import annotations

from pathlib import Path

from capture import CaptureError, SpeakerNormalizer, fit_speaker, measure_video


def calibration(source: str | None, smoothing: float = 1.0) -> SpeakerNormalizer | None:
    """The speaker's normalizer from ``source``: a JSON written by ``--save-calibration`` or a
    video of the speaker (lips closed and opened wide, as in speech); ``None`` without one."""
    if source is None:
        return None
    if Path(source).suffix.lower() == ".json":
        return SpeakerNormalizer.load(source)
    track = measure_video(source, smoothing=smoothing)
    if not track.found.any():
        raise CaptureError(f"--calibration {source}: no frame shows a face")
    return fit_speaker(track)
