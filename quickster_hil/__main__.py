import sys

from quickster_hil.cli import main

sys.exit(main())
