import sys

from graspopt.dataset.cli import main

sys.exit(main())
