import sys

from optiporous.cli import main

sys.exit(main())
