import sys

from graspopt.hands.cli import main

sys.exit(main())
