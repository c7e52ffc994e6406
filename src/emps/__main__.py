from emps.cli import main

raise SystemExit(main())
