import sys

from rpl_jax.commands.main import main

sys.exit(main())
