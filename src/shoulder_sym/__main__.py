"""``python -m shoulder_sym``: the ``shoulder-sym`` command line."""

from shoulder_sym.cli.app import main

raise SystemExit(main())
