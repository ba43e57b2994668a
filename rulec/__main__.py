"""``python -m rulec``: the command line, as the ``rulec`` script."""

from rulec.cli import main

raise SystemExit(main())
