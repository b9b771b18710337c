"""``python -m controller`` is the ``talkinghead`` command."""

from controller.cli import main

raise SystemExit(main())
