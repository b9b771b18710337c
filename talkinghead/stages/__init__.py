"""The stages commands and the live service compose; no stage imports :mod:`talkinghead.commands`.

- :mod:`~talkinghead.stages.session`: ``BusSession`` (bus bring-up and exit policy),
  ``play_utterance``, ``connected``, ``say()``.
- :mod:`~talkinghead.stages.simulator`: a head file's simulator (``sim_setup``,
  ``server_for_head``).
- :mod:`~talkinghead.stages.producer`: ``SynthesisProducer`` (text → one ``Timeline``).
- :mod:`~talkinghead.stages.audio`, :mod:`~talkinghead.stages.outputs`: audio sinks, live
  window, video.
- :mod:`~talkinghead.stages.mimic`, :mod:`~talkinghead.stages.speaker`: the head following a
  face live; the speaker's calibration.
"""
