"""``python -m crane_sim``: the same as the ``crane-sim`` command."""

try:
    from crane_sim.cli import main
except KeyboardInterrupt:  # Ctrl-C while the command line itself is imported
    raise SystemExit(130) from None

raise SystemExit(main())
