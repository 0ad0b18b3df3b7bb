from jamflow.cli import main

raise SystemExit(main())
