"""``python -m talkinghead`` is the ``talkinghead`` command."""

from talkinghead.cli import main

raise SystemExit(main())
