import sys

from rpl_jax.cli import main

sys.exit(main())
