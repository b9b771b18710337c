"""The stages commands and the live service compose; no stage imports :mod:`talkinghead.commands`.

- :mod:`~talkinghead.stages.bus`: ``BusSession`` (bus bring-up and exit policy, ``open()``/
  ``close(exc)``), ``connected``; :mod:`~talkinghead.stages.playback`: ``play_utterance``;
  :mod:`~talkinghead.stages.say`: ``say()`` as their composition.
- :mod:`~talkinghead.stages.simulator`: a head file's simulator (``sim_setup``,
  ``server_for_head``, ``start_sim``).
- :mod:`~talkinghead.stages.producer`: ``SynthesisProducer`` (text → one ``Timeline``).
- :mod:`~talkinghead.stages.audio`, :mod:`~talkinghead.stages.outputs`: audio sinks, live
  window, video.
- :mod:`~talkinghead.stages.mimic`, :mod:`~talkinghead.stages.speaker`: the head following a
  face live; the speaker's calibration.
"""
