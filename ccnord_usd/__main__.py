from ccnord_usd.cli import main

raise SystemExit(main())
