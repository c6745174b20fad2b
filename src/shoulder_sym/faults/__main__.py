"""``python -m shoulder_sym.faults``: the trust and fault tables (see trust.main)."""

from shoulder_sym.faults.trust import main

raise SystemExit(main())
