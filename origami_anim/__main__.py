import sys

from origami_anim.cli import main

sys.exit(main())
