from cdpr_drake.cli import main

raise SystemExit(main())
