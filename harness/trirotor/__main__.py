"""``python -m trirotor`` is the ``trirotor`` command."""

from trirotor.app.cli import main

raise SystemExit(main())
