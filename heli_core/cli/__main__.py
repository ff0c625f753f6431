"""python -m heli_core.cli: heli_core's commands without the service (see heli_core.cli)."""

from . import main

raise SystemExit(main())
