"""``python -m shoulder_sym``: the ``shoulder-sym`` command line."""

from .cli import main

raise SystemExit(main())
