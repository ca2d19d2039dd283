"""One module per command of the ``donutguide`` command line."""
