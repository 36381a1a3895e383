"""``python -m harness`` is the ``trirotor`` command."""

from harness.cli import main

raise SystemExit(main())
