"""``python -m r2r_toolkit.training.ppo [overrides]`` (:func:`r2r_toolkit.training.ppo.entry.main`)."""

from r2r_toolkit.training.ppo.entry import main

raise SystemExit(main())
