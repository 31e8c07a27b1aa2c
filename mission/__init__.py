"""Composing and running cosearch missions: builders, XML, runner, CLI, bundled worlds."""
