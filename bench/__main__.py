"""`python -m bench` runs the finbench command line."""

from bench.cli import main

main()
