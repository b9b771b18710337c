"""The app layer: the ``talkinghead`` command line, the ``say`` session stages, reports and
audio sinks.

It sits on top of every other package (``synthesis``, ``face``, ``controller``, ``sim``) and
holds no hardware logic of its own: the bus, map, safety limiter and player are
:mod:`controller`'s. The session stages (:mod:`talkinghead.stages.bus`, ``playback``,
``say``) are built so that one bus bring-up can serve many utterances, each with its own
producer and timeline.
"""
