"""Pipeline stages: thin modules that read run-directory inputs, call ``pipeline``, write outputs.

Each stage module defines ``NAME``, ``HELP``, ``add_arguments(parser)``, ``config(args)`` and
``run(args, folder, log)``. Stages never import each other; they meet through the run directory.
"""
