"""``python -m hardware.node``: run one device node (what ``rehab device`` runs)."""

from hardware.node.cli import main

raise SystemExit(main())
