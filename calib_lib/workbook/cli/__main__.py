"""``python -m calib_lib.workbook.cli``: the ``calib`` command."""

import sys

from calib_lib.workbook.cli import main

sys.exit(main())
