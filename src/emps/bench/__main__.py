"""``python -m emps.bench``: one benchmark configuration in its own process (``emps bench`` spawns it)."""

from emps.bench import main

raise SystemExit(main())
