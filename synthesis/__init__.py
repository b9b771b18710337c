"""Text to timed phones to articulatory trajectories.

The core types live in :mod:`synthesis.types`; the TTS front ends in
:mod:`synthesis.frontend`; the phone inventory in :mod:`synthesis.inventory`.
"""

from synthesis.types import PARAMETERS, PAUSE, Phone, Trajectory, Utterance

__all__ = ["PARAMETERS", "PAUSE", "Phone", "Trajectory", "Utterance"]
