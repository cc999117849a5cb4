import sys

from navkit.cli import main

sys.exit(main())
