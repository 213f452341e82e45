import sys

from origami_anim.cli import main

if __name__ == "__main__":  # not when a worker process is started from this module (multiprocessing's spawn)
    sys.exit(main())
