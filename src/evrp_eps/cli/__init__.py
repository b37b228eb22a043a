"""The ``evrp-eps`` command line: :func:`evrp_eps.cli.main.main` (also ``python -m evrp_eps``).

``main`` is deliberately not re-exported here: ``evrp_eps.cli.main`` stays the module.
"""
