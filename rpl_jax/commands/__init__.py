"""The command line (``rpl-jax``): one module per command group, over the library; nothing in
the library imports it (``.importlinter``)."""
