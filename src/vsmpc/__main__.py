import sys

from vsmpc.cli import main

sys.exit(main())
