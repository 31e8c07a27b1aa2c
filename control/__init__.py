"""Pure control maths for cosearch: image-frame P controller, imagined targets,
search-pattern legs and trajectory recording. No I/O, no other cosearch package."""

from control.command import VelocityCommand

__all__ = ["VelocityCommand"]
