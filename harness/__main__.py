"""``python -m trirotor`` is the ``trirotor`` command."""

from trirotor.cli import main

raise SystemExit(main())
