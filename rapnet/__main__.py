import sys

from rapnet.cli import main

sys.exit(main())
