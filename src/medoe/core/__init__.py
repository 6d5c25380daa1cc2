"""The lowest layer: typed configs (``config``), files written atomically (``io``), statistics (``stats``),
optimisers (``optim``), networks (``nets``), the JAX runtime (``runtime``) and progress display (``monitor``).
Imports nothing of medoe above it."""
