"""Sub-commands of the ``pillarflow`` CLI, one module each (see :mod:`pillarflow.cli`)."""
