"""The ``handik`` command line: one module per command, imported when it runs."""
