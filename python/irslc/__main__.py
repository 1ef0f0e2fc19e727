import sys

from irslc.cli import main

sys.exit(main())
