import sys

from flexmech.cli import main

sys.exit(main())
