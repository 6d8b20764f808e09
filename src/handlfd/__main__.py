import sys

from handlfd.cli import main

sys.exit(main())
