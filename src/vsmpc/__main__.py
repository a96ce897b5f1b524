import sys

from vsmpc.launch import main

sys.exit(main())
