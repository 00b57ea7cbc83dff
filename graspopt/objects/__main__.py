"""`python -m graspopt.objects`: see `graspopt.objects.cli`."""

from graspopt.objects.cli import main

raise SystemExit(main())
